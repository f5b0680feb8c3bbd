"""How many cores a run may use: the machine's, shared out among the jobs a launcher runs beside it.

A run uses its cores twice: ``optimizer.workers`` episodes at once, and torch's threads in
the GP fits. Two joblib jobs on two cores that each took both would oversubscribe them;
each job takes its share, ``cores / jobs`` (``experiment.workers_for`` runs 1.5 episode
threads per core of it, one on a single core; joblib's loky workers also start
with ``OMP_NUM_THREADS`` at ``cores // n_jobs``). The GP fits take one thread in every run
(``limit_torch_threads``). Ray and Slurm give a job its own CPUs, which its CPU affinity says.
"""

from __future__ import annotations

import os
import sys


def machine_cores() -> int:
    """The cores this process may run on (a cgroup or Slurm allocation narrows them)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def parallel_jobs() -> int:
    """Jobs running at once on this machine: a joblib sweep's ``n_jobs`` (negative counts back from
    every core, as joblib does), 1 for a single run or another launcher."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if not HydraConfig.initialized():
        return 1
    hydra_cfg = HydraConfig.get()
    launcher = hydra_cfg.launcher
    if hydra_cfg.mode != RunMode.MULTIRUN or "JoblibLauncher" not in str(launcher.get("_target_", "")):
        return 1
    cores, n_jobs = machine_cores(), int(launcher.get("n_jobs") or -1)
    return max(1, min(cores, n_jobs if n_jobs > 0 else cores + 1 + n_jobs))


def cores_per_job() -> int:
    """This job's share of the machine's cores (at least one)."""
    return max(1, machine_cores() // parallel_jobs())


def limit_torch_threads() -> None:
    """One torch thread for the GP fits, unless ``OMP_NUM_THREADS`` says otherwise.

    They fit tens of points: a second thread buys nothing there, and on a machine whose other
    core is busy it costs a great deal, each fit waiting at every barrier for the thread the
    other process holds up (measured in docs/design.md, "Scale"). Set before torch is imported, or on
    it when a launcher's worker already has it."""
    threads = int(os.environ.setdefault("OMP_NUM_THREADS", "1"))
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)
