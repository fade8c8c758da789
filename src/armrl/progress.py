"""Progress of long runs: a bar with count, ETA and a running metric on a terminal, and plain
lines at most every ``interval`` seconds otherwise (CI logs, pipes)."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO


class Progress:
    """``Progress(total, unit)(done, metric)`` reports; ``done`` counts up to ``total``."""

    def __init__(
        self,
        total: int,
        unit: str,
        label: str = "",
        stream: TextIO | None = None,
        interactive: bool | None = None,
        interval: float = 10.0,
        width: int = 28,
    ):
        self.total, self.unit, self.label = max(1, total), unit, label
        self.stream = sys.stderr if stream is None else stream
        self.interactive = self.stream.isatty() if interactive is None else interactive
        self.interval, self.width = interval, width
        self.start = time.monotonic()
        self.last_line = -float("inf")

    def line(self, done: int, metric: str = "") -> str:
        elapsed = time.monotonic() - self.start
        frac = min(1.0, done / self.total)
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("nan")
        eta_text = "--:--" if math.isnan(eta) else f"{int(eta // 60):d}:{int(eta % 60):02d}"
        filled = round(frac * self.width)
        bar = "#" * filled + "." * (self.width - filled)
        head = f"{self.label} " if self.label else ""
        tail = f"  {metric}" if metric else ""
        return (
            f"{head}[{bar}] {done}/{self.total} {self.unit} {100 * frac:3.0f}% ETA {eta_text}{tail}"
        )

    def __call__(self, done: int, metric: str = "") -> None:
        now = time.monotonic()
        finished = done >= self.total
        if self.interactive:
            self.stream.write("\r" + self.line(done, metric) + ("\n" if finished else ""))
            self.stream.flush()
        elif finished or now - self.last_line >= self.interval:
            self.stream.write(self.line(done, metric) + "\n")
            self.stream.flush()
            self.last_line = now
