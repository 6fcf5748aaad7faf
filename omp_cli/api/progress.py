"""A text progress bar on stderr that appears only once a run has taken a couple of seconds."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """
    Call with the fraction done (0 to 1); draws nothing for runs shorter than ``delay`` [s].

    On a terminal the bar redraws in place; elsewhere (a CI log) it prints a line every 10 %.
    """

    def __init__(
            self, label: str, delay: float = 2.0, stream: TextIO | None = None, width: int = 30):
        self.label, self.delay, self.width = label, delay, width
        self.stream = stream if stream is not None else sys.stderr
        self._start = time.monotonic()
        self._last_decile = -1
        self._drawn = False

    def __call__(self, fraction: float) -> None:
        elapsed = time.monotonic() - self._start
        if elapsed < self.delay and not self._drawn:
            return
        fraction = min(max(fraction, 0.0), 1.0)
        tty = self.stream.isatty()
        decile = int(fraction * 10)
        if not tty and decile == self._last_decile:
            return
        self._last_decile = decile
        filled = int(round(fraction * self.width))
        bar = '#' * filled + '-' * (self.width - filled)
        eta = elapsed * (1.0 - fraction) / fraction if fraction > 0 else float('nan')
        line = (f'{self.label} [{bar}] {fraction * 100:5.1f}% {elapsed:6.1f} s elapsed, '
                f'{eta:5.1f} s left')
        self.stream.write(('\r' + line) if tty else (line + '\n'))
        if tty and fraction >= 1.0:
            self.stream.write('\n')
        self.stream.flush()
        self._drawn = True
