"""Draw the thesis's figures from tracked runs: ``python -m allibot.report <sweep dir | MLflow experiment>``.

From the optimizations' ``result.json`` (files under a sweep directory, or the artifacts
of an MLflow experiment's parent runs): speed against slope (Fig. 6-3), best-so-far
against evaluation for each K_E (Fig. 6-2), speed per terrain (Table 2), and a GP's
response slices through the best run's optimum. Writes PNG files and ``report.md`` and
logs them to MLflow as a ``report`` run.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from allibot.errors import exit_with
from allibot.progress import Progress, format_done, format_params
from allibot.results import CONFIG_FILE, RESULT_FILE, Header, OptimizationResult, RunStatus, load_result
from allibot.tracking.plots import pyplot
from allibot.tracking.store import default_uri

TOOL = "allibot.report"
FIGURES = ("speed_vs_slope.png", "best_so_far.png", "speed_per_terrain.png", "response_slices.png")


@dataclass(frozen=True)
class Tracked:
    """A completed optimization's record and where it was found."""

    result: OptimizationResult
    source: str  # its run directory, or its MLflow run id
    experiment: str = "allibot"  # the MLflow experiment it was tracked in

    @property
    def header(self) -> Header:
        return self.result.header

    @property
    def best_speed(self) -> float | None:
        return self.result.best.speed_cm_s if self.result.best else None

    @property
    def confirmed_speed(self) -> float | None:
        confirmation = self.result.confirmation
        return confirmation.mean_speed_cm_s if confirmation else None

    @property
    def baseline_speed(self) -> float | None:
        return self.result.baseline.speed_cm_s if self.result.baseline else None

    @property
    def baseline_cost_of_transport(self) -> float | None:
        return self.result.baseline.mean_cost_of_transport if self.result.baseline else None

    @property
    def best_cost_of_transport(self) -> float | None:
        """The best trial's mean cost of transport (None in records without energy)."""
        best = self.result.best
        point = self.result.point(best.index) if best else None
        return point.mean_cost_of_transport if point else None


def _completed(result) -> bool:
    return isinstance(result, OptimizationResult) and result.status == RunStatus.COMPLETED


def load_from_dir(folder: Path) -> list[Tracked]:
    found = []
    for path in sorted(folder.rglob(RESULT_FILE)):
        result = load_result(path)
        if _completed(result):
            config = path.parent / CONFIG_FILE
            experiment = OmegaConf.load(config).tracking.experiment if config.exists() else "allibot"
            found.append(Tracked(result, str(path.parent), experiment))
    return found


def load_from_mlflow(
    experiment: str, uri: str, sweep: str | None, progress: Progress | None = None
) -> list[Tracked]:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        exit_with(TOOL, f"no MLflow experiment '{experiment}' in {uri}")
    query = "attributes.status = 'FINISHED'" + (f" and tags.sweep = '{sweep}'" if sweep else "")
    runs = client.search_runs([exp.experiment_id], filter_string=query, max_results=5000)
    parents = [
        r for r in runs if "mlflow.parentRunId" not in r.data.tags and r.data.tags.get("mode") == "optimize"
    ]
    found = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, run in enumerate(parents, start=1):
            result = load_result(Path(client.download_artifacts(run.info.run_id, RESULT_FILE, tmp)))
            if _completed(result):
                found.append(Tracked(result, run.info.run_id, experiment))
            if progress:
                progress.log(format_done(n, len(parents), progress.elapsed, "records downloaded from MLflow"))
    return found


def finish(plt, fig, ax, path: Path) -> None:
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def mean_sd(values: list[float]) -> tuple[float, float]:
    return statistics.mean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)


def speed_vs_slope(results: list[Tracked], out: Path) -> list[str] | None:
    land = [r for r in results if r.header.terrain == "rough" and r.header.gait == "trot" and r.best_speed]
    by_slope = defaultdict(list)
    for r in land:
        by_slope[r.header.slope_deg].append(r)
    if len(by_slope) < 2:
        return None
    slopes = sorted(by_slope)
    best = [mean_sd([r.best_speed for r in by_slope[s]]) for s in slopes]
    base = [mean_sd([r.baseline_speed for r in by_slope[s] if r.baseline_speed]) for s in slopes]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    ax.errorbar(slopes, [b[0] for b in best], yerr=[b[1] for b in best], marker="o", capsize=3, label="tuned")
    ax.errorbar(
        slopes,
        [b[0] for b in base],
        yerr=[b[1] for b in base],
        marker="s",
        capsize=3,
        ls="--",
        label="hand-tuned baseline",
    )
    ax.set_xlabel("slope (deg, uphill positive)")
    ax.set_ylabel("mean speed (cm/s)")
    ax.set_title("Speed against slope, rough floor (thesis Fig. 6-3)", fontsize=9)
    finish(plt, fig, ax, out / FIGURES[0])
    rows = ["| slope (deg) | tuned speed (cm/s) | baseline (cm/s) | runs |", "|---|---|---|---|"]
    rows += [
        f"| {s:+g} | {b[0]:.2f} ± {b[1]:.2f} | {h[0]:.2f} | {len(by_slope[s])} |"
        for s, b, h in zip(slopes, best, base, strict=True)
    ]
    return [f"## Speed against slope\n\n![]({FIGURES[0]})\n", *rows]


def best_so_far_by_budget(results: list[Tracked], out: Path) -> list[str] | None:
    by_budget = defaultdict(list)
    for r in results:
        by_budget[int(r.result.optimizer["max_evaluations"])].append(r)
    if not by_budget:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    rows = ["| K_E | K_S | median best (cm/s) | runs |", "|---|---|---|---|"]
    for budget in sorted(by_budget):
        curves = [np.array(r.result.best_so_far(), dtype=float) for r in by_budget[budget]]  # None -> nan
        length = min(len(c) for c in curves)
        median = np.nanmedian([c[:length] for c in curves], axis=0)
        ax.plot(np.arange(1, length + 1), median, marker=".", label=f"K_E = {budget}")
        rows.append(
            f"| {budget} | {by_budget[budget][0].result.optimizer['seed_points']} | {median[-1]:.2f} "
            f"| {len(curves)} |"
        )
    ax.set_xlabel("evaluation")
    ax.set_ylabel("best mean speed so far (cm/s)")
    ax.set_title("Best so far against evaluations (thesis Fig. 6-2)", fontsize=9)
    finish(plt, fig, ax, out / FIGURES[1])
    return [f"## Best so far, per budget K_E\n\n![]({FIGURES[1]})\n", *rows]


def speed_per_terrain(results: list[Tracked], out: Path) -> list[str] | None:
    cases = defaultdict(list)
    for r in results:
        if r.best_speed:
            cases[(r.header.terrain, r.header.slope_deg, r.header.gait)].append(r)
    if not cases:
        return None
    keys = sorted(cases)
    labels = [f"{t} {s:+g}°" if t != "water" else "water" for t, s, _ in keys]
    best = [mean_sd([r.best_speed for r in cases[k]]) for k in keys]
    base = [mean_sd([r.baseline_speed for r in cases[k] if r.baseline_speed]) for k in keys]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    x = np.arange(len(keys))
    ax.bar(x - 0.2, [b[0] for b in base], 0.4, yerr=[b[1] for b in base], label="baseline", capsize=3)
    ax.bar(x + 0.2, [b[0] for b in best], 0.4, yerr=[b[1] for b in best], label="tuned", capsize=3)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("mean speed (cm/s)")
    ax.set_title("Speed per terrain (thesis Tables 2-3)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(out / FIGURES[2])
    plt.close(fig)
    rows = [
        "| case | gait | baseline (cm/s) | tuned (cm/s) | confirmed (cm/s) | improvement | reached "
        "| baseline CoT | tuned CoT | runs |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, k, b, h in zip(labels, keys, best, base, strict=True):
        confirmed = [r.confirmed_speed for r in cases[k] if r.confirmed_speed is not None]
        reached = sum(r.result.best.reached for r in cases[k]), sum(r.result.best.runs for r in cases[k])
        base_cot = mean_or_dash([r.baseline_cost_of_transport for r in cases[k]])
        best_cot = mean_or_dash([r.best_cost_of_transport for r in cases[k]])
        rows.append(
            f"| {label} | {k[2]} | {h[0]:.2f} | {b[0]:.2f} | {mean_or_dash(confirmed)} "
            f"| {b[0] / h[0]:.2f}x | {reached[0]}/{reached[1]} | {base_cot} | {best_cot} | {len(cases[k])} |"
        )
    notes = [
        "",
        "CoT: cost of transport, the servos' electrical energy / (m g × displacement along the course), "
        "mean over the optimizations that measured it (docs/results.md); - where none did "
        "(the robot, records of earlier versions).",
    ]
    return [f"## Speed per terrain\n\n![]({FIGURES[2]})\n", *rows, *notes]


def mean_or_dash(values: list[float | None]) -> str:
    """The mean of the values there are, to two decimals; ``-`` when there are none."""
    present = [v for v in values if v is not None]
    return f"{statistics.mean(present):.2f}" if present else "-"


def response_slices(results: list[Tracked], out: Path) -> list[str] | None:
    """A GP (as the optimizer fits one) on the best run's trials, sliced through its best point."""
    runs = [r for r in results if r.best_speed]
    if not runs:
        return None
    run = max(runs, key=lambda r: r.best_speed)
    names = list(run.result.search_space)
    done = run.result.completed_trials()
    if len(done) < 3:
        return None
    import torch
    from botorch.fit import fit_gpytorch_mll
    from botorch.models import SingleTaskGP
    from botorch.models.transforms import Normalize, Standardize
    from gpytorch.mlls import ExactMarginalLogLikelihood

    bounds = torch.tensor([run.result.search_space[n] for n in names], dtype=torch.float64).T
    x = torch.tensor([[t.params[n] for n in names] for t in done], dtype=torch.float64)
    y = torch.tensor([[t.mean_speed_cm_s] for t in done], dtype=torch.float64)
    model = SingleTaskGP(
        x, y, input_transform=Normalize(len(names), bounds=bounds), outcome_transform=Standardize(1)
    )
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    best = torch.tensor([run.result.best.params[n] for n in names], dtype=torch.float64)
    plt = pyplot()
    fig, axes = plt.subplots(1, len(names), figsize=(3 * len(names), 3), dpi=110, squeeze=False)
    for i, (name, ax) in enumerate(zip(names, axes[0], strict=True)):
        grid = torch.linspace(float(bounds[0, i]), float(bounds[1, i]), 60, dtype=torch.float64)
        xs = best.repeat(60, 1)
        xs[:, i] = grid
        with torch.no_grad():
            post = model.posterior(xs)
        mean, sd = post.mean.squeeze(-1).numpy(), post.variance.clamp_min(0).sqrt().squeeze(-1).numpy()
        ax.plot(grid.numpy(), mean, color="tab:blue")
        ax.fill_between(grid.numpy(), mean - 2 * sd, mean + 2 * sd, alpha=0.2, color="tab:blue")
        ax.plot(x[:, i].numpy(), y[:, 0].numpy(), "k.", alpha=0.5)
        ax.axvline(float(best[i]), color="tab:red", ls="--")
        ax.set_xlabel(name)
        if i == 0:
            ax.set_ylabel("speed (cm/s)")
    fig.suptitle(
        f"GP slices through the best point ({run.header.terrain} {run.header.slope_deg:+g}°, {run.header.gait})",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out / FIGURES[3])
    plt.close(fig)
    params = format_params({n: run.result.best.params[n] for n in names})
    return [
        f"## Response of the best run\n\n![]({FIGURES[3]})\n",
        f"Best {run.best_speed:.2f} cm/s at {params} ({run.source}); "
        f"mean ± 2σ of a GP fitted to its {len(done)} completed trials, observations as dots.",
    ]


def write_report(results: list[Tracked], out: Path, title: str, progress: Progress | None = None) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    sections = [f"# allibot report: {title}\n", f"{len(results)} completed optimization(s).\n"]
    makers = (speed_vs_slope, best_so_far_by_budget, speed_per_terrain, response_slices)
    for n, make in enumerate(makers, start=1):
        lines = make(results, out)
        if lines:
            sections.append("\n".join(lines) + "\n")
        if progress:
            progress.log(f"{format_done(n, len(makers), progress.elapsed, 'figures drawn')} ({make.__name__})")
    page = out / "report.md"
    page.write_text("\n".join(sections))
    return page


def log_report(out: Path, uri: str, experiment: str, sweep: str | None) -> str:
    from allibot.tracking.store import ensure_experiment, open_client, with_retry

    client = open_client(uri)
    tags = {"mode": "report", **({"sweep": sweep} if sweep else {})}
    run = with_retry(
        lambda: client.create_run(ensure_experiment(client, experiment, uri), run_name="report", tags=tags)
    )
    for path in sorted(out.iterdir()):
        with_retry(lambda p=path: client.log_artifact(run.info.run_id, str(p)))
    with_retry(lambda: client.set_terminated(run.info.run_id))
    return run.info.run_id


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m allibot.report", description=__doc__.splitlines()[0])
    parser.add_argument("source", help="a sweep (or run) directory, or an MLflow experiment name")
    parser.add_argument("--out", type=Path, help="where to write the figures (default: <dir>/report)")
    parser.add_argument("--tracking-uri", default=None, help="MLflow store (default: ./outputs/mlflow.db)")
    parser.add_argument("--sweep", default=None, help="with an experiment name: only this sweep's runs")
    parser.add_argument("--no-mlflow", action="store_true", help="do not log the report to MLflow")
    args = parser.parse_args(argv)
    progress = Progress()
    uri = args.tracking_uri or default_uri()
    source = Path(args.source)
    if source.is_dir():
        results, sweep = load_from_dir(source), str(source.resolve())
        out = args.out or source / "report"
    else:
        results, sweep = load_from_mlflow(args.source, uri, args.sweep, progress), args.sweep
        out = args.out or Path("outputs") / "reports" / args.source
    if not results:
        exit_with(TOOL, f"no completed optimization found in '{args.source}'")
    page = write_report(results, out, args.source, progress)
    print(f"wrote {page} ({len(results)} optimizations)")
    if not args.no_mlflow:
        experiment = results[0].experiment
        print(f"logged to MLflow run {log_report(out, uri, experiment, sweep)} ({uri})")


if __name__ == "__main__":
    main()
