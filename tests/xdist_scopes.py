"""The suite's work units for pytest-xdist's ``--dist loadscope``: a module's tests stay on one
worker, except in the modules of ``SPLIT_BY_FIRST_PARAMETER``, whose tests are grouped by their
first parameter's id instead (``test_hardware.py``'s emulator: the mirror's tests on one worker,
the AVR's on the other, each with its own module-scoped emulator).

``LoadScopeScheduling._split_scope`` is pytest-xdist's override point for the grouping (its own
``LoadFileScheduling`` overrides it), not a documented API: ``TESTED_XDIST`` names the version
this was written against, and ``tests/test_xdist_scopes.py`` checks the grouping on it.
"""

from __future__ import annotations

import pytest
from xdist.scheduler import LoadScopeScheduling

TESTED_XDIST = "3.9"
SPLIT_BY_FIRST_PARAMETER = ("tests/test_hardware.py",)


def work_unit(nodeid: str) -> str:
    """The scope ``nodeid`` runs in: its module (or class), or in a module of
    ``SPLIT_BY_FIRST_PARAMETER`` its module and its first parameter's id."""
    scope = nodeid.rsplit("::", 1)[0]
    module, _, name = nodeid.partition("::")
    if module in SPLIT_BY_FIRST_PARAMETER and name.endswith("]") and "[" in name:
        return f"{module}[{name[name.index('[') + 1 : -1].split('-', 1)[0]}]"
    return scope


class ParameterScopeScheduling(LoadScopeScheduling):
    """``--dist loadscope`` with ``work_unit``'s scopes."""

    def _split_scope(self, nodeid: str) -> str:
        return work_unit(nodeid)


@pytest.hookimpl(tryfirst=True, optionalhook=True)  # optional: a run with -p no:xdist has no such hook
def pytest_xdist_make_scheduler(config: pytest.Config, log):
    """``ParameterScopeScheduling`` for ``--dist loadscope``; xdist's own for any other mode."""
    return ParameterScopeScheduling(config, log) if config.getvalue("dist") == "loadscope" else None
