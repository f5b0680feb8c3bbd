"""Leave the process without the interpreter's teardown, module by module.

Why: once torch, Ax and MLflow are loaded, tearing every module down is a noticeable share
of a short command's wall time, and of every joblib worker's exit, which its launcher waits
for. Nothing is lost by skipping it: the exit handlers (logging, MLflow, a launcher's
workers) still run and the standard streams are flushed.

The switch: ``ALLIBOT_FAST_EXIT=0`` in the environment exits the ordinary way (to debug an
exit handler, or a tool that needs the full teardown).
"""

from __future__ import annotations

import atexit
import os
import sys
import threading
from typing import NoReturn

SWITCH = "ALLIBOT_FAST_EXIT"


def enabled() -> bool:
    """Whether the fast exit is on: unless ``ALLIBOT_FAST_EXIT=0``."""
    return os.environ.get(SWITCH, "1") != "0"


def exit_now(code: int | str | None) -> NoReturn:
    """Exit with ``code`` as ``sys.exit`` would (a string is printed, then code 1), skipping the
    teardown. While another non-daemon thread runs, or with the switch off, it is ``sys.exit``."""
    if not enabled() or any(
        t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread()
    ):
        sys.exit(code)
    if isinstance(code, str):
        print(code, file=sys.stderr)
        code = 1
    _run_exit_handlers_and_leave(code or 0)


def leave_without_teardown() -> None:
    """For a launcher's worker process (joblib's loky), which its launcher ends on its own: at the
    worker's exit, the other exit handlers run, then the process leaves as ``exit_now`` does.
    Call it again after every job, so that it stays the last handler registered, which runs first."""
    if not enabled():
        return
    atexit.unregister(_leave_at_exit)
    atexit.register(_leave_at_exit)


def _leave_at_exit() -> None:
    atexit.unregister(_leave_at_exit)  # every other handler runs once: this one ran first
    _run_exit_handlers_and_leave(0)


def _run_exit_handlers_and_leave(code: int) -> NoReturn:
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
