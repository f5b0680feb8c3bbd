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
        self.stream.write(f"[{self.elapsed:7.1f}s] {text}\n")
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
