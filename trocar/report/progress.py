"""A small progress bar with ETA on stderr (no dependency; quiet when stderr is not a TTY
except for one line every few percent)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``with Progress(total, "runs") as bar: ... bar.advance(label)``."""

    def __init__(
        self, total: int, unit: str = "runs", stream: TextIO | None = None, enabled: bool = True
    ) -> None:
        self.total = max(int(total), 1)
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.done = 0
        self.t0 = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_pct = -100.0

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.enabled and self._tty:
            self.stream.write("\n")
            self.stream.flush()

    def advance(self, label: str = "") -> None:
        self.done += 1
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else float("inf")
        pct = 100.0 * self.done / self.total
        width = 28
        fill = int(width * self.done / self.total)
        line = (
            f"[{'#' * fill}{'.' * (width - fill)}] {self.done}/{self.total} {self.unit} "
            f"{elapsed:5.0f} s elapsed, ETA {eta:4.0f} s  {label}"
        )
        if self._tty:
            self.stream.write("\r" + line[:150].ljust(150))
            self.stream.flush()
        elif pct - self._last_pct >= 10 or self.done == self.total:
            self._last_pct = pct
            self.stream.write(line + "\n")
            self.stream.flush()
