"""The command line as a user meets it: help, evaluate, result.json, and one-line errors."""

from __future__ import annotations

import pytest
from hydra import initialize_config_dir
from hydra.core.global_hydra import GlobalHydra

from allibot.config.compose import CONF_DIR
from allibot.config.help import app_help, config_groups
from allibot.config.schema import register_configs
from allibot.core.fast_exit import SWITCH, exit_now
from tests.allibot_cli import HEADER_KEYS, allibot, assert_refused_in_one_line, read_record, run_record, succeed


@pytest.mark.parametrize(("code", "status"), [(None, None), (3, 3), ("a message", "a message")])
def test_with_the_fast_exit_switched_off_exit_now_is_sys_exit(monkeypatch, code, status):
    monkeypatch.setenv(SWITCH, "0")
    with pytest.raises(SystemExit) as exc:
        exit_now(code)
    assert exc.value.code == status


def test_help_lists_the_config_groups(tmp_path):
    out = allibot("--help", cwd=tmp_path)
    assert out.returncode == 0
    for group in ("backend:", "gait:", "optimizer:", "robot:", "terrain:"):
        assert group in out.stdout
    assert "mode=evaluate" in out.stdout


def test_help_lists_the_groups_and_options_hydra_lists(tmp_path, monkeypatch):
    """allibot renders --help itself (Hydra's listing takes 1.5 s): the same groups and options as
    Hydra's own config loader finds, a user's folder with a new option and a nested group included."""
    user = tmp_path / "allibot_conf"
    (user / "terrain").mkdir(parents=True)
    (user / "terrain" / "grass.yaml").write_text("friction: 0.6\n")
    (user / "extras" / "deep").mkdir(parents=True)
    (user / "extras" / "deep" / "one.yaml").write_text("a: 1\n")
    monkeypatch.chdir(tmp_path)
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        loader = GlobalHydra.instance().config_loader()

        def hydra_groups(parent: str) -> dict[str, list[str]]:
            found = {}
            for name in loader.list_groups(parent):
                group = f"{parent}/{name}" if parent else name
                if group != "hydra":
                    if options := loader.get_group_options(group):
                        found[group] = sorted(options)
                    found.update(hydra_groups(group))
            return found

        expected = hydra_groups("")
    assert config_groups() == dict(sorted(expected.items()))
    assert expected["terrain"] == ["base_terrain", "grass", "rough", "slip", "water"]
    assert expected["extras/deep"] == ["one"]
    page = app_help([])
    assert "terrain: base_terrain, grass, rough, slip, water\n" in page and "$" not in page
    assert app_help(["hydra.help.template=mine"]) is None  # an overridden template: Hydra renders it
    assert app_help(["--config-dir", str(tmp_path)]) is None  # another config folder: Hydra lists it


def test_evaluate_writes_the_result_contract(tmp_path):
    run_dir = tmp_path / "run"
    out = succeed(
        "mode=evaluate",
        "optimizer.repeats=2",
        "terrain=rough",
        "slope=0",
        "backend=mujoco",
        f"hydra.run.dir={run_dir}",
        cwd=tmp_path,
    )
    result = read_record(run_dir)
    for key in (
        *HEADER_KEYS,
        "params",
        "speeds_cm_s",
        "mean_speed_cm_s",
        "travel_times_s",
        "reached_goal",
    ):
        assert key in result, key
    assert result["mode"] == "evaluate" and result["backend"] == "mujoco" and result["terrain"] == "rough"
    assert result["reached_goal"] == [True, True]
    assert len(result["speeds_cm_s"]) == len(result["travel_times_s"]) == 2
    assert 1.0 <= result["mean_speed_cm_s"] <= 25.0
    assert result["params"]["T"] == 4.5
    assert "run 2/2" in out.stderr and "mean speed" in out.stderr


@pytest.mark.parametrize(
    "override, key",
    [
        ("terrain=lava", "terrain"),
        ("backend=gazebo", "backend"),
        ("slope=steep", "slope"),
        ("slope=40", "slope"),
        ("gait.search_space.T=[6,3]", "gait.search_space.T"),
        ("gait.params.T=0", "gait.params.T"),
        ("optimizer.repeats=-1", "optimizer.repeats"),
        ("mode=train", "mode"),
        ("robot.leg.thigh_length=-0.1", "robot.leg.thigh_length"),
        ("gait.params.A_B=80", "gait.params.A_B"),
        ("optimizer.seed_points=20", "optimizer.seed_points"),
        ("-m slope=0,99", "slope"),
    ],
)
def test_bad_input_is_one_line_naming_the_key(tmp_path, override, key):
    assert_refused_in_one_line(tmp_path, override, key)


def test_a_users_own_config_folder_adds_options(tmp_path):
    terrain = tmp_path / "allibot_conf" / "terrain"
    terrain.mkdir(parents=True)
    (terrain / "grass.yaml").write_text("defaults:\n  - base_terrain\n  - _self_\nname: grass\nfriction: 0.6\n")
    short = ("mode=evaluate", "optimizer.repeats=1", "task.timeout_s=5")
    record = run_record(tmp_path / "run", "terrain=grass", *short, cwd=tmp_path)
    assert record["terrain"] == "grass"
    # Its friction reached the engine: the walk is the built-in floor's at friction 0.6, not at its own 1.0.
    same = run_record(tmp_path / "rough_0.6", "terrain=rough", "terrain.friction=0.6", *short, cwd=tmp_path)
    rough = run_record(tmp_path / "rough", "terrain=rough", *short, cwd=tmp_path)
    assert record["speeds_cm_s"] == same["speeds_cm_s"] != rough["speeds_cm_s"]
    assert record["displacements_m"] == same["displacements_m"] != rough["displacements_m"]


def test_water_with_a_slope_warns_in_one_line_and_runs_level(tmp_path):
    run_dir = tmp_path / "run"
    out = succeed(
        "mode=evaluate",
        "terrain=water",
        "gait=anguilliform",
        "slope=5",
        "optimizer.repeats=1",
        "task.timeout_s=5",
        f"hydra.run.dir={run_dir}",
        cwd=tmp_path,
    )
    warnings = [line for line in out.stderr.splitlines() if line.startswith("allibot: warning:")]
    assert warnings == ["allibot: warning: slope: 5 is ignored on water (the surface is level)"]
    assert read_record(run_dir)["terrain"] == "water"
