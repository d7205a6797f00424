"""A plain-text progress bar on a stream (stderr), redrawn in place with carriage returns."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    """
    Draw ``label [#####-----]  50%`` on ``stream``, redrawn only when the percentage changes.

    Call it as ``bar(done, total)`` (the ``bag.reader.Progress`` signature), ``bar.stage(label)``
    to start a new stage, ``bar.close()`` to end the line. ``enabled=False`` draws nothing.
    """

    def __init__(self, stream: TextIO | None = None, *, width: int = 30, enabled: bool = True) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.enabled = enabled
        self.label = ""
        self._last: int | None = None
        self._drawn = False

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
        self.stream.write(f"\r{self.label:<24} [{bar}] {percent:3d}%")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the bar's line (if anything was drawn)."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


def format_duration(seconds: float) -> str:
    """Return ``seconds`` as ``H:MM:SS`` (``--:--`` when unknown)."""
    if not seconds >= 0.0 or seconds == float("inf"):
        return "--:--"
    whole = round(seconds)
    return f"{whole // 3600}:{whole % 3600 // 60:02d}:{whole % 60:02d}"


class RateLine:
    """
    Draw ``label  done/total unit  rate unit/s  ETA H:MM:SS`` on ``stream``, redrawn in place.

    The rate is the mean since the first call; the ETA assumes it holds. Call as ``line(done,
    total)``; ``close()`` ends the line. ``enabled=False`` draws nothing (e.g. not a terminal).
    """

    def __init__(self, label: str, unit: str, stream: TextIO | None = None, *, enabled: bool = True) -> None:
        self.label = label
        self.unit = unit
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self._start: float | None = None
        self._drawn = False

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
        self.stream.write(
            f"\r{self.label} {done}/{total} {self.unit}  {rate_text} {self.unit}/s  ETA {format_duration(eta)}  "
        )
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the line (if anything was drawn)."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
