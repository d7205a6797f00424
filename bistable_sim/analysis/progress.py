"""
The progress lines of every command, on a stream (stderr), redrawn in place with carriage returns.

``ProgressBar`` (stages and a percentage: analyze_bag, recover_bag, reproduce_paper, the
cycle-branch command) and ``RateLine`` (count, rate and ETA: bistable_atlas). Commands draw them
only when stderr is a terminal.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class _Line:
    """A line redrawn in place on ``stream`` (stderr by default); ``enabled=False`` draws nothing."""

    def __init__(self, stream: TextIO | None, enabled: bool) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self._drawn = False

    def _draw(self, text: str) -> None:
        self.stream.write("\r" + text)
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the line (if anything was drawn)."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


class ProgressBar(_Line):
    """
    Draw ``label [#####-----]  50%`` on ``stream``, redrawn only when the percentage changes.

    Call it as ``bar(done, total)`` (the ``bag.reader.Progress`` signature), ``bar.stage(label)``
    to start a new stage, ``bar.close()`` to end the line. ``enabled=False`` draws nothing.
    """

    def __init__(self, stream: TextIO | None = None, *, width: int = 30, enabled: bool = True) -> None:
        super().__init__(stream, enabled)
        self.width = width
        self.label = ""
        self._last: int | None = None

    def stage(self, label: str) -> None:
        """Start a new stage called ``label``."""
        self.label = label
        self._last = None

    def __call__(self, done: int, total: int) -> None:
        """Show ``done`` of ``total`` in the current stage."""
        if not self.enabled:
            return
        percent = 100 if total <= 0 else max(0, min(100, 100 * done // total))
        if percent == self._last:
            return
        self._last = percent
        filled = self.width * percent // 100
        bar = "#" * filled + "-" * (self.width - filled)
        self._draw(f"{self.label:<24} [{bar}] {percent:3d}%")



def format_duration(seconds: float) -> str:
    """Return ``seconds`` as ``H:MM:SS`` (``--:--`` when unknown)."""
    if not seconds >= 0.0 or seconds == float("inf"):
        return "--:--"
    whole = round(seconds)
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


class RateLine(_Line):
    """
    Draw ``label  done/total unit  rate unit/s  ETA H:MM:SS`` on ``stream``, redrawn in place.

    The rate is the mean since the first call; the ETA assumes it holds. Call as ``line(done,
    total)``; ``close()`` ends the line. ``enabled=False`` draws nothing (e.g. not a terminal).
    """

    def __init__(self, label: str, unit: str, stream: TextIO | None = None, *, enabled: bool = True) -> None:
        super().__init__(stream, enabled)
        self.label = label
        self.unit = unit
        self._start: float | None = None

    def __call__(self, done: int, total: int) -> None:
        """Show ``done`` of ``total``."""
        if not self.enabled:
            return
        now = time.monotonic()
        if self._start is None:
            self._start = now
        elapsed = now - self._start
        rate = done / elapsed if elapsed > 0 and done > 0 else float("nan")
        eta = (total - done) / rate if rate > 0 else float("nan")
        rate_text = f"{rate:.3g}" if rate == rate else "-"
        self._draw(f"{self.label} {done}/{total} {self.unit}  {rate_text} {self.unit}/s  ETA {format_duration(eta)}  ")

