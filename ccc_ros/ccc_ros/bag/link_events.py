"""When perception's links to each BSM sender appear, drop and come back: read from /perception/links of a bag.

The times the dissertation compares in §5.4 (Fig. 5.5: first causal t1, converged t2; Fig. 5.6, a cut-in: the
indicator (5.12) dropping, coming back, and the link length (5.26) converging at its new value) are read from
what the truck's perception_node published, so a graph run (``ccc run``) and an open-loop replay
(``ccc replay``) are judged by the same code. ``link_length`` is the message's, counted from the truck (the
dissertation's n of the vehicle ahead of the truck is ``link_length - 1``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

# columns of the per-report rows of one sender (NaN while perception does not list it)
COLUMNS = ("causal", "concentration", "lag_phase", "link_length", "converged", "discrepancy", "prediction_rms")


def switches(t, x) -> tuple[list[float], list[float]]:
    """Times where the 0/1 series x (NaN = 0) turns on and where it turns off."""
    x = np.nan_to_num(np.asarray(x, dtype=float))
    on = np.flatnonzero(np.diff(np.r_[0.0, x]) > 0)
    off = np.flatnonzero(np.diff(np.r_[0.0, x]) < 0)
    return [float(t[k]) for k in on], [float(t[k]) for k in off]


def _row(s) -> tuple:
    return (s.causal, s.concentration, s.lag_phase, s.link_length, s.converged, s.discrepancy,
            s.prediction_rms if s.prediction_rms >= 0 else np.nan)


def read_links(bag: str | Path, sender: int | None = None) -> dict:
    """Truth speeds (``t``, ``v``; empty without /sim/truth) and, per sender id, the report stamps ``rt`` and
    rows ``rep`` (:data:`COLUMNS`) of /perception/links. ``sender`` given: only that sender, under ``rt``/``rep``
    at the top level as well."""
    from .reader import read_messages, stamp_s   # here: the offline study imports switches without rosbags
    tt, speeds, rt, reps = [], [], [], {}
    for topic, _, m in read_messages(bag, ["/sim/truth", "/perception/links"]):
        t = stamp_s(m.header.stamp)
        if topic == "/sim/truth":
            tt.append(t)
            speeds.append(list(m.speed))
            continue
        rt.append(t)
        listed = {int(s.temporary_id): s for s in m.senders}
        for sid in listed.keys() - reps.keys():
            if sender is None or sid == sender:
                reps[sid] = [(np.nan,) * len(COLUMNS)] * (len(rt) - 1)
        for sid, rows in reps.items():
            rows.append(_row(listed[sid]) if sid in listed else (np.nan,) * len(COLUMNS))
    out = {"t": np.array(tt), "v": np.array(speeds), "rt": np.array(rt),
           "senders": {sid: np.array(rows, dtype=float).reshape(-1, len(COLUMNS)) for sid, rows in reps.items()}}
    if sender is not None:
        out["rep"] = out["senders"].get(sender, np.full((len(rt), len(COLUMNS)), np.nan))
    return out


def link_events(rt: np.ndarray, rep: np.ndarray, cut_in_s: float | None = None) -> dict:
    """One sender's first causal / converged times, every drop of the indicator with the time it comes back and
    the time the link converges again (and at which length); with a cut-in time, the Fig. 5.6 numbers: the link
    length before it, the drop after it, the recovery and the first time it is converged at a new length."""
    on, off = switches(rt, rep[:, 0])
    conv_on, _ = switches(rt, rep[:, 4])
    n = rep[:, 3]
    conv = np.nan_to_num(rep[:, 4]) > 0
    res = {"t1_causal_s": on[0] if on else None, "t2_converged_s": conv_on[0] if conv_on else None,
           "indicator_on_s": on, "indicator_off_s": off,
           "n_final": int(n[conv][-1]) if conv.any() else None}
    drops = []
    for x in off:
        before = conv & (rt < x)
        back = next((y for y in on if y > x), None)
        again = next((y for y in conv_on if y > x), None)
        k = None if again is None else int(np.searchsorted(rt, again))
        drops.append({"drop_s": x, "recovered_s": back, "reconverged_s": again,
                      "link_length_before": int(n[before][-1]) if before.any() else None,
                      "link_length_after": None if k is None else int(n[k])})
    res["drops"] = drops
    if cut_in_s is not None:
        before = conv & (rt < cut_in_s)
        res["n_before_cut_in"] = int(n[before][-1]) if before.any() else None
        res["drop_after_cut_in_s"] = next((x for x in off if x >= cut_in_s), None)
        res["recover_after_cut_in_s"] = next((x for x in on if x > cut_in_s), None)
        new = conv & (rt > cut_in_s) & (n != res["n_before_cut_in"])
        res["converged_new_length_s"] = float(rt[new][0]) if new.any() else None
    return res


def senders_link_events(bag: str | Path) -> dict[str, dict]:
    """:func:`link_events` of every sender perception listed in the bag (keys: the temporary ids as text)."""
    run = read_links(bag)
    return {str(sid): link_events(run["rt"], rep) for sid, rep in sorted(run["senders"].items())}
