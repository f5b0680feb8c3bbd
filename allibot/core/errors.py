"""The project's exceptions and exit codes: the bottom layer, importing nothing of allibot.

Every module raises these (as dm_control defines ``PhysicsError`` in its lowest layer),
so nothing needs to import upward to name an error. ``str()`` of each is the one line a
user sees; every command-line tool maps them to the same exit codes.
"""

from __future__ import annotations

import sys
import traceback
from pathlib import Path
from typing import NoReturn

EXIT_OK = 0
EXIT_FAILED = 1  # a run stopped on an unexpected error: everything completed is kept and resumable
EXIT_USAGE = 2  # bad input (config, data, a device that cannot be opened): nothing ran
EXIT_INTERRUPTED = 130  # Ctrl-C: the robot was stopped, everything completed is kept


class AllibotError(Exception):
    """Base of the errors allibot reports to the user in one line."""


class ConfigError(AllibotError, ValueError):
    """A bad configuration value; ``str()`` names the key and what is allowed."""


class BackendFault(AllibotError, RuntimeError):
    """The backend cannot run the robot (a link, a camera): the run fails with this reason."""


class TrackingError(AllibotError):
    """The MLflow tracking store cannot be used (``tracking.uri``)."""


def describe(exc: BaseException) -> str:
    """``Type: first line of the message`` (library messages run to pages)."""
    first = (str(exc).strip().splitlines() or [""])[0][:300]
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def append_traceback(log: Path) -> None:
    """The exception being handled, in full, at the end of the run's log."""
    with open(log, "a") as f:
        f.write(traceback.format_exc())


def exit_with(tool: str, message: str, code: int = EXIT_USAGE) -> NoReturn:
    """The one line every allibot tool ends with on bad input: ``<tool>: error: <message>``."""
    print(f"{tool}: error: {message}", file=sys.stderr)
    raise SystemExit(code)
