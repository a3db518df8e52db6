"""Speed profiles of the head vehicle: constant, sinusoid, steps, recorded CSV."""
from __future__ import annotations

import csv
import math
from typing import Callable

import numpy as np

from ..network import MAX_SPEED_MPS, NetworkError, Profile
from .disturbances import SampledSignal


class SpeedProfile:
    """v0(t) [m/s] for t >= 0; piecewise-linear between recorded samples, held after the last one."""

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], description: str,
                 at_instant: Callable[[float], float] | None = None) -> None:
        self._fn = fn
        self.description = description
        # the same value at one instant on floats (the chain asks once per step)
        self._at_instant = at_instant

    def __call__(self, t):
        if self._at_instant is not None and type(t) is float:
            return self._at_instant(t)
        out = self._fn(np.asarray(t, dtype=float))
        return out if np.ndim(out) else float(out)


def read_csv_speed(path: str, column: str, time_column: str | None = None, dt: float = 0.1,
                   start: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Read a speed column (and optionally a time column) from a CSV; skips leading metadata rows.

    The header row is the first row that contains ``column``. Rows with an empty or non-numeric speed
    raise :class:`NetworkError` naming file, line and column, and so does a speed above the plausibility limit
    MAX_SPEED_MPS; the time axis starts at 0.

    Raises:
        NetworkError: missing column, bad value, fewer than two samples.
    """
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header_line = next((k for k, r in enumerate(rows) if column in [c.strip() for c in r]), None)
    if header_line is None:
        raise NetworkError(f"{path}: no column {column!r}")
    header = [c.strip() for c in rows[header_line]]
    ci = header.index(column)
    ti = header.index(time_column) if time_column else None
    if time_column and time_column not in header:
        raise NetworkError(f"{path}: no time column {time_column!r}")
    times, speeds = [], []
    for k, r in enumerate(rows[header_line + 1:], start=header_line + 2):
        if not r or not "".join(r).strip() or r[0].lstrip().startswith("#"):      # blank or a comment
            continue
        try:
            speeds.append(float(r[ci]))
            times.append(float(r[ti]) if ti is not None else len(times) * dt)
        except (ValueError, IndexError):
            raise NetworkError(f"{path}:{k}: column {column!r}: bad value "
                               f"{r[ci] if ci < len(r) else '<missing>'!r}") from None
        if not math.isfinite(speeds[-1]) or speeds[-1] < 0:
            raise NetworkError(f"{path}:{k}: column {column!r}: speed {speeds[-1]!r} is not a finite value >= 0")
        if speeds[-1] > MAX_SPEED_MPS:
            raise NetworkError(f"{path}:{k}: column {column!r}: speed {speeds[-1]!r} is implausible: <= "
                               f"{MAX_SPEED_MPS:g} m/s (a plausibility limit, README 'Scenario YAML')")
    t = np.asarray(times) - times[0] if times else np.asarray(times)
    v = np.asarray(speeds)
    keep = t >= start
    t, v = t[keep] - start, v[keep]
    if len(t) < 2:
        raise NetworkError(f"{path}: column {column!r} has fewer than two samples after start={start}")
    return t, v


def make_profile(profile: Profile) -> SpeedProfile:
    """Build the head vehicle's speed profile from its scenario description."""
    p = profile.params
    if profile.kind == "constant":
        speed = p["speed"]
        return SpeedProfile(lambda t: np.full_like(t, speed), f"constant {speed} m/s")
    if profile.kind == "sinusoid":
        mean, amp, om, t0, ph = p["mean"], p["amplitude"], p["omega"], p["start"], p.get("phase", 0.0)
        # before ``start`` the head holds the value the sinusoid starts from (phase pi/2 gives a cosine)
        return SpeedProfile(lambda t: mean + amp * np.sin(om * np.maximum(t - t0, 0.0) + ph),
                            f"{mean} + {amp} sin({om} (t - {t0}) + {ph}) m/s")
    if profile.kind == "steps":
        times, speeds = np.asarray(p["times"]), np.asarray(p["speeds"])
        return SpeedProfile(lambda t: np.interp(t, times, speeds), f"ramps through {list(speeds)} m/s",
                            SampledSignal(times, speeds))
    t, v = read_csv_speed(p["path"], p["column"], p.get("time_column"), p["dt"], p["start"])
    return SpeedProfile(lambda tt: np.interp(tt, t, v), f"{p['path']}:{p['column']} ({t[-1]:.1f} s)",
                        SampledSignal(t, v))
