"""Videos (docs/results.md, "Videos"): each engine's video decodes, has the frames and size it should,
shows something, shows the robot moving more than a standing robot, shows the water when swimming;
the run shown is the measured run (its speed, bit for bit); an optimization leaves best.mp4 and
baseline.mp4 in its run folder and on its MLflow parent, with the record's speeds unchanged.

Small on purpose: 128 × 96 pixels and 3 simulated seconds per engine run (a timeout on the 1 m
course), and the smallest optimization (``TINY``) at the CLI.
"""

from __future__ import annotations

import numpy as np
import pytest
from mlflow.tracking import MlflowClient

from allibot.config import load_config
from allibot.env.experiment import Experiment
from allibot.render.recording import FPS, record_run
from allibot.render.video import read_video
from tests.allibot_cli import TINY, assert_refused_in_one_line, mlflow_runs, python, read_record, with_video
from tests.backend_factory import SIM_BACKENDS

SIZE = (128, 96)
SHORT = ["task.timeout_s=3"]
TROT = {"A_K": 30.0, "A_B": 30.0, "T": 3.0}
STANDING = {"A_H": 0.0, "A_K": 0.0, "A_B": 0.0}  # no joint swings: the robot stays where it stands
POINT = 7


def measured_and_shown(tmp_path, overrides: list[str], tuned: dict[str, float]):
    """The first run of point ``POINT`` measured as an optimization measures it, then recorded."""
    cfg = load_config([*overrides, *SHORT])
    experiment = Experiment.of(cfg)
    params = experiment.params_with(tuned)
    speed = experiment.evaluate_point(params, 1, point=POINT).speeds_cm_s[0]
    experiment.close()
    recording = record_run(cfg, params, POINT, speed, tmp_path / "run.mp4", SIZE)
    return cfg, speed, recording


def first_last_difference(frames: np.ndarray) -> float:
    return float(np.abs(frames[-1].astype(float) - frames[0].astype(float)).mean())


def blue_fraction(frame: np.ndarray) -> float:
    r, g, b = (frame[:, :, k].astype(int) for k in range(3))
    return float(((b > r + 40) & (b > g + 20)).mean())


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_each_engines_video_is_the_measured_run_decodable_sized_not_blank_and_moving(tmp_path, engine):
    cfg, speed, recording = measured_and_shown(tmp_path, [f"backend={engine}"], TROT)
    assert recording.path == tmp_path / "run.mp4", recording.note
    assert recording.episode.speed_cm_s == speed  # bit for bit: rendering changed nothing
    assert not list(tmp_path.glob("*.part"))
    meta, frames = read_video(recording.path)
    assert meta["codec"] == "h264" and meta["size"] == SIZE and meta["fps"] == pytest.approx(FPS)
    ticks = round(recording.episode.travel_time_s * cfg.task.control_hz)
    assert len(frames) == recording.frames == ticks // round(cfg.task.control_hz / FPS)
    assert frames.shape[1:] == (SIZE[1], SIZE[0], 3)
    assert min(float(f.std()) for f in frames) > 10  # every frame shows a scene, none is blank

    _, _, standing = measured_and_shown(tmp_path / "standing", [f"backend={engine}"], STANDING)
    _, still = read_video(standing.path)
    floor = first_last_difference(still)
    assert first_last_difference(frames) > max(3 * floor, 2.0), (first_last_difference(frames), floor)


@pytest.mark.parametrize("engine", SIM_BACKENDS)
def test_the_swim_video_shows_the_water(tmp_path, engine):
    _, speed, recording = measured_and_shown(
        tmp_path, [f"backend={engine}", "terrain=water", "gait=anguilliform"], {"A_B": 30.0, "T": 3.0}
    )
    assert recording.path is not None, recording.note
    _, frames = read_video(recording.path)
    assert blue_fraction(frames[0]) > 0.5 and blue_fraction(frames[-1]) > 0.5
    if engine == "mujoco":  # its floor is brown (PyBullet's is chequered blue and white)
        _, _, land = measured_and_shown(tmp_path / "land", [f"backend={engine}"], TROT)
        _, land_frames = read_video(land.path)
        assert blue_fraction(land_frames[0]) < 0.05


def test_a_run_that_is_not_the_recorded_one_writes_no_video(tmp_path):
    cfg = load_config(SHORT)
    experiment = Experiment.of(cfg)
    params = experiment.params_with(TROT)
    experiment.close()
    recording = record_run(cfg, params, POINT, 1.234, tmp_path / "run.mp4", SIZE)
    assert recording.path is None and "not the recorded 1.23 cm/s" in recording.note
    assert not list(tmp_path.iterdir())


def test_the_robot_has_no_renderer_and_no_link_is_opened(tmp_path):
    cfg = load_config(["backend=robot", "backend.port=/dev/does-not-exist"])
    recording = record_run(cfg, cfg.gait.params, 0, 1.0, tmp_path / "run.mp4")
    assert recording.path is None and recording.note == "backend=robot has no renderer"


def test_an_optimization_leaves_its_videos_in_its_folder_and_on_its_parent_run_its_speeds_unchanged(tmp_path):
    runs = {}
    for video in ("true", "false"):
        run_dir = tmp_path / video
        out = python(
            "-m",
            "allibot",
            *TINY,
            f"tracking.video={video}",
            f"hydra.run.dir={run_dir}",
            cwd=tmp_path,
            env=with_video(),
        )
        assert out.returncode == 0, out.stderr[-3000:]
        runs[video] = (run_dir, read_record(run_dir), out.stderr)
    run_dir, record, stderr = runs["true"]
    last = stderr.strip().splitlines()[-1]
    assert "video: wrote best.mp4 (the confirmation's first run" in last and "baseline.mp4" in last
    assert "MLflow run" in stderr.strip().splitlines()[-2]  # the summary line came first
    for name, point in (("best.mp4", record["confirmation"]), ("baseline.mp4", record["baseline"])):
        meta, frames = read_video(run_dir / name)
        ticks = round(point["travel_times_s"][0] * 50)  # task.control_hz
        assert meta["size"] == (640, 480) and len(frames) == ticks // 2
    (parent,), _ = mlflow_runs(tmp_path, record["mlflow_run_id"])
    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}")
    artifacts = {a.path for a in client.list_artifacts(parent.info.run_id)}
    assert {"best.mp4", "baseline.mp4", "result.json"} <= artifacts
    # Rendering changed no speed: the record is the one of the same run without videos.
    without_dir, without, _ = runs["false"]
    assert not list(without_dir.glob("*.mp4"))

    def speeds(r: dict) -> list:
        points = [r["baseline"], *r["trials"], r["confirmation"]]
        return [(p["speeds_cm_s"], p["travel_times_s"]) for p in points]

    assert speeds(record) == speeds(without)


def test_evaluate_writes_its_video_after_its_record(tmp_path):
    run_dir = tmp_path / "run"
    out = python(
        "-m",
        "allibot",
        "mode=evaluate",
        "optimizer.repeats=1",
        *SHORT,
        f"hydra.run.dir={run_dir}",
        cwd=tmp_path,
        env=with_video(),
    )
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stderr.strip().splitlines()
    assert "wrote" in lines[-2] and "result.json" in lines[-2]
    travel = read_record(run_dir)["travel_times_s"][0]
    assert lines[-1].endswith(f"video: wrote {run_dir / 'video.mp4'} (run 1, {travel:g} s)")
    _, frames = read_video(run_dir / "video.mp4")
    assert len(frames) == round(travel * 50) // 2


def test_tracking_video_takes_true_or_false(tmp_path):
    assert_refused_in_one_line(tmp_path, "tracking.video=sometimes", "tracking.video")
