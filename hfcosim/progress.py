"""Progress of long work on stderr, shared by every command."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Progress on stderr: a rewritten line on a terminal, a line per 10 % otherwise."""

    def __init__(self, label: str, stream: TextIO = sys.stderr) -> None:
        self.label, self.stream = label, stream
        self.tty = stream.isatty()
        self.start = time.perf_counter()
        self.last_decile = -1

    def __call__(self, fraction: float, t: float) -> None:
        elapsed = time.perf_counter() - self.start
        text = f"{self.label}: {100 * fraction:5.1f} %  t = {t:.3f} s  ({elapsed:.1f} s elapsed)"
        if self.tty:
            self.stream.write("\r" + text)
        elif int(10 * fraction) > self.last_decile:
            self.last_decile = int(10 * fraction)
            self.stream.write(text + "\n")
        self.stream.flush()

    def done(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
