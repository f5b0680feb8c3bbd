"""``mode=evaluate``: run ``gait.params`` ``optimizer.repeats`` times and report the speeds."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from allibot.episode import EpisodeResult
from allibot.experiment import Experiment
from allibot.progress import Progress, format_speed
from allibot.results import RESULT_FILE, EvaluateResult, Header, save_result


def describe(result: EpisodeResult) -> str:
    detail = f" ({result.reason})" if result.reason else ""
    return f"{result.status}, {format_speed(result.speed_cm_s)}, {result.travel_time_s:.1f} s{detail}"


def run_evaluate(cfg: DictConfig, run_dir: Path, progress: Progress | None = None) -> EvaluateResult:
    progress = progress or Progress()
    repeats = int(cfg.optimizer.repeats)
    experiment = Experiment(cfg)
    try:
        params = experiment.baseline_params
        progress.log(
            f"evaluate {cfg.gait.name} on {cfg.terrain.name} {cfg.slope:+g} deg ({cfg.backend.name}), "
            f"{repeats} run(s): " + ", ".join(f"{k}={v:g}" for k, v in params.items())
        )

        def report(k: int, episode: EpisodeResult) -> None:
            progress.log(f"run {k + 1}/{repeats}: {describe(episode)}")

        point = experiment.evaluate_point(params, repeats, point=0, on_episode=report)
    finally:
        experiment.close()
    result = EvaluateResult.of(
        Header.from_config(cfg), point.summary(), point.reached_goal, [e.reason for e in point.episodes]
    )
    save_result(run_dir / RESULT_FILE, result)
    progress.log(
        f"mean speed {format_speed(point.mean_speed_cm_s)}, reached goal {sum(point.reached_goal)}/{repeats}; "
        f"wrote {run_dir / RESULT_FILE}"
    )
    return result
