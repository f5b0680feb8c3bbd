"""Progress lines: redrawn in place on a terminal, plain log lines otherwise (CI, files)."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping
from typing import TextIO


def format_speed(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f} cm/s"


def format_params(params: Mapping[str, float]) -> str:
    return ", ".join(f"{k}={v:.3g}" for k, v in params.items())


def format_duration(seconds: float) -> str:
    """``45 s``, ``3 min 05 s``, ``1 h 02 min``."""
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


def format_done(done: int, total: int, elapsed: float, what: str) -> str:
    """``3/10 jobs done, about 1 min 45 s left`` (``what`` = "jobs done"): the rest at the mean pace so far."""
    text = f"{done}/{total} {what}"
    if 0 < done < total:
        text += f", about {format_duration(elapsed / done * (total - done))} left"
    return text


def stamped(elapsed: float, text: str) -> str:
    """A progress line as every allibot tool writes it: seconds since the start, then the text."""
    return f"[{elapsed:7.1f}s] {text}"


class Progress:
    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stderr
        self.live = self.stream.isatty()
        self.started = time.monotonic()
        self._open_line = False

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.started

    def update(self, text: str) -> None:
        """A transient status: overwritten on a terminal, skipped in logs."""
        if self.live:
            self.stream.write(f"\r\033[K{text}")
            self.stream.flush()
            self._open_line = True

    def log(self, text: str) -> None:
        """A line that stays."""
        self._close_line()
        self.stream.write(stamped(self.elapsed, text) + "\n")
        self.stream.flush()

    def error(self, text: str) -> None:
        """The one line that says why a run stopped, spelled as every allibot error is."""
        self._close_line()
        self.stream.write(f"allibot: error: {text}\n")
        self.stream.flush()

    def _close_line(self) -> None:
        if self._open_line:
            self.stream.write("\r\033[K")
            self._open_line = False
