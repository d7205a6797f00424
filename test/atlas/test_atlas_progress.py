"""The run's progress line: points, points/s and ETA, redrawn in place; nothing when disabled."""

from __future__ import annotations

import io
import re

from bistable_sim.analysis.progress import RateLine, format_duration


def test_rate_line_shows_rate_and_eta():
    stream = io.StringIO()
    line = RateLine("atlas", "points", stream)
    line(0, 100)
    line(40, 100)
    line.close()
    text = stream.getvalue()
    assert text.startswith("\ratlas 0/100 points") and text.endswith("\n")
    last = text.strip("\n").split("\r")[-1]
    assert re.match(r"atlas 40/100 points  \S+ points/s  ETA (\d+:\d\d:\d\d|--:--)", last), last


def test_disabled_line_draws_nothing():
    stream = io.StringIO()
    line = RateLine("atlas", "points", stream, enabled=False)
    line(1, 2)
    line.close()
    assert stream.getvalue() == ""


def test_format_duration():
    assert format_duration(3725.4) == "1:02:05"
    assert format_duration(float("nan")) == "--:--"
    assert format_duration(float("inf")) == "--:--"
