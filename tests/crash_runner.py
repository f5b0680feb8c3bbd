"""``python -m allibot`` with a fault at an exact point: the Nth call of a public method.

    python tests/crash_runner.py MODULE:Class.method N ACTION -- <allibot arguments>

ACTION, just before that call runs: ``kill`` (SIGKILL: power lost, nothing cleaned up),
``sigint`` (a real Ctrl-C delivered to the process) or ``raise`` (an unexpected
``RuntimeError`` inside the loop). The point is exact, so a test names where the run
dies instead of guessing it from sleep timings.
"""

from __future__ import annotations

import functools
import importlib
import os
import signal
import sys

INJECTED = "injected fault"


def arm(target: str, call: int, action: str) -> None:
    module, qualname = target.split(":")
    cls_name, method = qualname.split(".")
    cls = getattr(importlib.import_module(module), cls_name)
    original = getattr(cls, method)
    calls = 0

    @functools.wraps(original)
    def faulty(self, *args, **kwargs):
        nonlocal calls
        calls += 1
        if calls == call:
            if action == "kill":
                os.kill(os.getpid(), signal.SIGKILL)
            elif action == "sigint":
                os.kill(os.getpid(), signal.SIGINT)
            elif action == "raise":
                raise RuntimeError(INJECTED)
        return original(self, *args, **kwargs)

    setattr(cls, method, faulty)


if __name__ == "__main__":
    target, call, action, sep, *allibot_args = sys.argv[1:]
    assert sep == "--" and action in ("kill", "sigint", "raise"), sys.argv
    arm(target, int(call), action)
    from allibot.cli.app import main

    sys.argv = ["allibot", *allibot_args]
    main()
