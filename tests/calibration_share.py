"""``simulate_share`` that also writes which process ran it: a calibration's worker processes are
spawned, so a test sees them only through a file (``ALLIBOT_TEST_SHARES``, one pid a line)."""

from __future__ import annotations

import os

from allibot.sim2real.calibration import simulate_share

SHARES = "ALLIBOT_TEST_SHARES"


def recording_share(cfg, points, repeats):
    with open(os.environ[SHARES], "a") as log:
        log.write(f"{os.getpid()}\n")
    return simulate_share(cfg, points, repeats)
