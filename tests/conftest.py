from __future__ import annotations

import os

import pytest

from allibot.config import load_config
from tests.xdist_scopes import pytest_xdist_make_scheduler  # noqa: F401  (a hook: the suite's work units)

# No videos from the suite's hundreds of runs, in this process and every one it starts (the CLI's,
# forked or not); tests/test_video.py turns them on where it checks them (docs/results.md, "Videos").
os.environ["ALLIBOT_VIDEO"] = "0"


@pytest.fixture
def compose():
    """The project config with overrides, typed, as the command line hands it on."""
    return lambda *overrides: load_config(list(overrides))
