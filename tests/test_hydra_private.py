"""The Hydra internal behind ``allibot/config/hydra_private.py`` still answers as the adapter does.

If a Hydra upgrade moves ``Hydra.get_mode`` or changes what it reads, these tests fail naming
the installed version, before a command line runs in the wrong mode.
"""

from __future__ import annotations

import hydra
import pytest
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from allibot.config.compose import CONF_DIR
from allibot.config.hydra_private import HYDRAS_GET_MODE, TESTED_HYDRA, mode_on_the_command_line
from allibot.config.schema import register_configs

UPGRADE_HINT = (
    f"Hydra {hydra.__version__} (the adapter was written against {TESTED_HYDRA}): "
    "re-check allibot/config/hydra_private.py"
)


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["seed=3", "terrain=slip"],
        ["seed=1,2"],
        ["experiment=terrain_study"],
        ["hydra.mode=MULTIRUN", "seed=1,2"],
        ["hydra.mode=RUN"],
        ["++hydra.mode=MULTIRUN"],
        ["hydra.mode=SWEEP"],
    ],
)
def test_the_mode_read_from_the_command_line_is_the_one_hydra_composes(overrides):
    assert hydra.__version__.startswith(TESTED_HYDRA), UPGRADE_HINT
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3", job_name="allibot"):
        composed = HYDRAS_GET_MODE(GlobalHydra.instance().hydra, "config", list(overrides))
    assert mode_on_the_command_line(list(overrides)) == composed, UPGRADE_HINT
