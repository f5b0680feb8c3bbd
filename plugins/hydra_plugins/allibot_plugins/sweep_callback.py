"""Group a multirun sweep in MLflow and summarise it.

Before the first job: create the tracking store and experiment, so that parallel jobs
do not race to create one sqlite file. Each job tags its parent run ``sweep=<sweep dir>``
(filter in the UI with ``tags.sweep = '...'``). After the last job: one line per job.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


class SweepCallback(Callback):
    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if config.get("mode") != "optimize":
            return
        from allibot.tracking.store import ensure_experiment, open_client, resolve_uri

        uri = resolve_uri(config.tracking.uri)
        ensure_experiment(open_client(uri), config.tracking.experiment, uri)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from allibot.progress import format_speed
        from allibot.results import RESULT_FILE, EvaluateResult, load_result

        sweep_dir = Path(config.hydra.sweep.dir)
        rows = []
        for path in sorted(sweep_dir.glob(f"*/{RESULT_FILE}"), key=lambda p: p.parent.name):
            result = load_result(path)
            overrides = path.parent / ".hydra" / "overrides.yaml"
            label = " ".join(OmegaConf.load(overrides)) if overrides.exists() else path.parent.name
            if isinstance(result, EvaluateResult):
                rows.append(f"  {label}: {format_speed(result.mean_speed_cm_s)}")
                continue
            factor = result.improvement_factor
            rows.append(
                f"  {label}: {format_speed(result.best.speed_cm_s if result.best else None)}"
                + (f", {factor:.2f}x the baseline" if factor else "")
            )
        if rows:
            log.info("sweep %s: %d job(s)\n%s", sweep_dir, len(rows), "\n".join(rows))
