"""One progress line for a suite: cells done / running / failed of the total, and an ETA.

Both executors report through :class:`SuiteProgress` (``start`` as a cell starts running, ``finish``
as it ends), so the line reads the same whichever runs the cells. On a terminal the line is
redrawn in place (``\\r``) and the per-cell messages print above it; elsewhere (logs, CI, tests)
every change is one plain line, so nothing depends on terminal control codes.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import TextIO


def format_duration(seconds: float) -> str:
    """``45 s``, ``12 min``, ``3.5 h``."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 90 * 60:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


@dataclass
class SuiteProgress:
    """Counts of a suite's cells and the line that shows them."""

    total: int
    """Every cell of the suite, the ones already finished before this call included."""
    done: int = 0
    """Cells finished (before this call or in it)."""
    label: str = "cells"
    stream: TextIO | None = None
    """Where the line goes (default: stdout)."""
    tty: bool | None = None
    """Redraw in place; default: whether ``stream`` is a terminal."""
    running: set[str] = field(default_factory=set)
    failed: int = 0
    finished_here: int = 0
    """Cells that ended (ok or failed) in this call: the ETA's rate."""
    started_at: float = field(default_factory=time.perf_counter)
    _drawn: bool = False

    def __post_init__(self):
        self.stream = self.stream or sys.stdout
        if self.tty is None:
            self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def eta_s(self) -> float | None:
        """Seconds left at the rate cells ended so far in this call (None before the first one ends)."""
        left = self.total - self.done - self.failed
        if left <= 0:
            return 0.0
        if not self.finished_here:
            return None
        return left * (time.perf_counter() - self.started_at) / self.finished_here

    def line(self) -> str:
        eta = self.eta_s()
        return (f"{self.label}: {self.done} done / {len(self.running)} running / {self.failed} failed / {self.total} total, "
                f"ETA {'—' if eta is None else format_duration(eta)}")

    def show(self) -> None:
        """Draw the line (in place on a terminal, one new line otherwise)."""
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
            self._drawn = True
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def message(self, text: str) -> None:
        """A line above the progress line (e.g. ``cell: ok in 30 s``)."""
        if self.tty and self._drawn:
            self.stream.write("\r\033[K")
        self.stream.write(text + "\n")
        self.stream.flush()

    def start(self, name: str) -> None:
        self.running.add(name)
        self.show()

    def finish(self, name: str, ok: bool, text: str | None = None) -> None:
        self.running.discard(name)
        self.finished_here += 1
        if ok:
            self.done += 1
        else:
            self.failed += 1
        if text:
            self.message(text)
        self.show()

    def close(self) -> None:
        """End the in-place line (a terminal's cursor goes to the next line)."""
        if self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
