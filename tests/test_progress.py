"""Progress reporting: a redrawn bar on a terminal, throttled plain lines elsewhere."""

from __future__ import annotations

import io

from armrl.progress import Progress


def test_non_interactive_prints_throttled_lines_and_the_last():
    out = io.StringIO()
    bar = Progress(100, "trials", "run", stream=out, interactive=False, interval=3600)
    for done in (10, 20, 50, 100):
        bar(done, "survival 0.2 s")
    lines = out.getvalue().splitlines()
    assert len(lines) == 2  # the first report, then the final one; the rest were throttled
    assert "10/100 trials" in lines[0] and "100/100 trials 100%" in lines[1]
    assert "survival 0.2 s" in lines[1] and "\r" not in out.getvalue()


def test_interactive_redraws_one_line_with_eta():
    out = io.StringIO()
    bar = Progress(4, "iterations", stream=out, interactive=True)
    for done in range(1, 5):
        bar(done)
    text = out.getvalue()
    assert text.count("\r") == 4 and text.endswith("\n")
    assert "[" + "#" * 28 + "] 4/4 iterations" in text and "ETA" in text
