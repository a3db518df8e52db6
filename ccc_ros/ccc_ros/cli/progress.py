"""Progress of a long command on stderr (stdout stays the command's result, e.g. ``--json``).

On a terminal it is a tqdm bar; otherwise (a pipe, a log file, CI) one plain line each time another 10 % of
the total is done, so a log holds at most eleven lines per command. ``quiet`` silences both.
"""
from __future__ import annotations

import math
import sys
from typing import TextIO

PLAIN_STEP = 0.1     # a plain line every 10 % of the total


class Progress:
    """``update(done, note)`` with ``done`` in the unit of ``total`` (sim seconds, bag seconds, rows)."""

    def __init__(self, desc: str, total: float, unit: str, quiet: bool = False, stream: TextIO | None = None,
                 tty: bool | None = None, decimals: int = 1) -> None:
        if not (math.isfinite(total) and total > 0):
            raise ValueError(f"progress total: {total!r} must be a finite number > 0")
        self.desc, self.total, self.unit, self.quiet = desc, float(total), unit, quiet
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.done = 0.0
        self.decimals = decimals           # of the amounts shown: 1 for seconds, 0 for counted things
        self._next_line = PLAIN_STEP       # the fraction at which the next plain line is due
        self._bar = None
        if not quiet and self.tty:
            from tqdm import tqdm          # imported only when a bar is shown (`ccc --help` stays light)
            self._bar = tqdm(total=self.total, desc=desc, unit=unit, file=self.stream, dynamic_ncols=True,
                             bar_format=f"{{l_bar}}{{bar}}| {{n:.{decimals}f}}/{{total:.{decimals}f}} {unit} "
                                        "[{elapsed}<{remaining}]{postfix}")

    def update(self, done: float, note: str = "") -> None:
        """Set the amount done so far (it never goes back) and a short note (e.g. ``min gap 12.3 m``)."""
        done = min(max(float(done), self.done), self.total)
        step, self.done = done - self.done, done
        if self.quiet:
            return
        if self._bar is not None:
            if note:
                self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(step)
            return
        fraction = done / self.total
        if fraction + 1e-12 >= self._next_line:
            self._line(fraction, note)
            while self._next_line <= fraction + 1e-12:
                self._next_line += PLAIN_STEP

    def _line(self, fraction: float, note: str) -> None:
        d = self.decimals
        text = f"{self.desc}: {math.floor(100 * fraction + 1e-9):3d} % ({self.done:.{d}f}/{self.total:.{d}f} {self.unit})"
        print(text + (f", {note}" if note else ""), file=self.stream, flush=True)

    def close(self) -> None:
        """End the bar (the plain lines need no end)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
