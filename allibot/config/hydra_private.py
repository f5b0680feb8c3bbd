"""The one place allibot reaches into Hydra internals, for what Hydra 1.3 has no public API for.

Before a run, ``@hydra.main`` composes the whole config once only to read ``hydra.mode``
(``Hydra.get_mode``), then composes it again for the run. Composing is the slowest part of
a command's start, and no config of this project sets ``hydra.mode``: the command line does
(``-m``, ``hydra.mode=...``), so the mode is read from there. ``tests/test_hydra_private.py``
checks that this gives Hydra's own answer and fails naming the installed Hydra version if an
upgrade moves the method.
"""

from __future__ import annotations

from hydra._internal.hydra import Hydra
from hydra.types import RunMode

TESTED_HYDRA = "1.3"  # the Hydra minor version these internals were read from
MODE_KEY = "hydra.mode="
HYDRAS_GET_MODE = Hydra.get_mode  # Hydra's own, which the tests compare with


def mode_on_the_command_line(overrides: list[str]) -> RunMode | None:
    """The ``hydra.mode`` the overrides set (the last one wins), or None, as Hydra's config has it
    when nothing sets it (``@hydra.main`` then runs one job, or a sweep with ``-m``)."""
    mode = None
    for override in overrides:
        text = override.lstrip("+")
        if text.startswith(MODE_KEY):
            # A value that is no mode: None here, and the run's compose says what is wrong.
            mode = RunMode.__members__.get(text.removeprefix(MODE_KEY))
    return mode


def read_the_mode_from_the_command_line() -> None:
    """``Hydra.get_mode`` replaced by ``mode_on_the_command_line``, for this process."""
    Hydra.get_mode = lambda self, config_name, overrides: mode_on_the_command_line(overrides)
