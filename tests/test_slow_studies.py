"""Long studies (`python -m pytest -m slow`): the thesis defaults end to end, on land and in water."""

from __future__ import annotations

import json

import pytest

from tests.allibot_cli import allibot

pytestmark = pytest.mark.slow


@pytest.mark.parametrize(
    "overrides, least_gain",
    [([], 1.5), (["terrain=water", "gait=anguilliform"], 1.3)],
    ids=["trot-rough", "swim"],
)
def test_the_thesis_default_optimization_beats_its_baseline(tmp_path, overrides, least_gain):
    run_dir = tmp_path / "run"
    out = allibot(*overrides, f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads((run_dir / "result.json").read_text())
    assert sum(t["status"] == "completed" for t in result["trials"]) == 15
    assert result["improvement_factor"] > least_gain
