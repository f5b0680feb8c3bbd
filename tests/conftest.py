from __future__ import annotations

import pytest

from allibot.config import load_config


@pytest.fixture
def compose():
    """The project config with overrides, typed, as the command line hands it on."""
    return lambda *overrides: load_config(list(overrides))
