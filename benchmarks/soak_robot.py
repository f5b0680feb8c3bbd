"""A day with the robot, rehearsed: an emulated robot optimization under random faults, checked.

    python benchmarks/soak_robot.py [--minutes 60] [--min-faults 100] [--wall-minutes 180] [--seed 0]
                                    [--firmware avr] [--hogs 2] [--out benchmarks/out/soak]

Starts the emulator (``--firmware``, in lock-step, ``--speed 0``) and ``--hogs`` CPU hogs, then
a robot optimization on it long enough to outlast the soak (Sobol points, so the optimizer's
cost stays flat). Faults arrive at random instants (``--seed``), each logged with its
simulated and wall time in ``<out>/faults.jsonl`` (the robot's ground truth goes to
``<out>/truth.json`` at the end):

- on the link and the camera, through the emulator's ``/fault``: ``drop`` (the radio gone both
  ways), ``silence`` (nothing reaches the robot), ``corrupt`` and ``truncate`` (the robot's
  frames damaged), ``stall`` (the camera frozen), ``occlude`` (the red marker hidden), each for
  0.3-3 simulated seconds;
- ``second_host``: another allibot that ignores the port's lock asks for the robot, while the
  first holds it (it is put off while a restarted host has not asked for the robot yet: the
  robot is then free, and the second would rightly take it);
- ``ctrl_c`` and ``kill_9`` of the host, which is then resumed (``resume=<run dir>``).

It stops (Ctrl-C, as a user would) once ``--minutes`` of simulated time have passed and at
least ``--min-faults`` faults were injected (or at ``--wall-minutes``, and says so), then
checks the record against the faults: every trial completed, failed with a fault's reason,
or abandoned by a Ctrl-C or kill; no trial index missing or twice; every run the robot
made is in the record (measured, retried or cut short by an interrupt); the MLflow store
holds each trial with the record's status and speed; the robot's ground truth shows one
session per run (never two hosts); and every second host was refused in one line with
exit code 2. It prints one table and exits 1 if a check failed.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import time
import urllib.request
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from allibot.core.clock import Slot, Slots  # noqa: E402
from tests.emulator_process import GOAL, cpu_hogs, emulator_process, robot_args  # noqa: E402

LINK_FAULTS = ("drop", "silence", "corrupt", "truncate", "stall", "occlude")
HOST_FAULTS = ("second_host", "ctrl_c", "kill_9")
KINDS = LINK_FAULTS + HOST_FAULTS
MEAN_GAP_S = 25.0  # simulated s between two faults, on average
FLOCK_IGNORED = ROOT / "tests" / "flock_ignored.py"
IN_USE = "is in use by another host (one host per robot)"
# What a run or trial the faults ended says (docs/hardware.md, the robot backend's faults).
FAULT_REASONS = ("serial link", "watchdog", "camera stalled", "marker lost", "interrupted", "no answer")


class Soak:
    def __init__(self, args: argparse.Namespace, emulator: dict[str, str]) -> None:
        self.args, self.emulator = args, emulator
        self.out: Path = args.out
        self.run_dir = self.out / "run"
        self.rng = random.Random(args.seed)
        self.faults: list[dict] = []
        self.resumes = 0
        self.unexpected_exits: list[int] = []  # the host ending with no fault to end it
        self.second_hosts: list[tuple[int, str]] = []
        self.env = {**os.environ, "PYTHONPATH": str(ROOT), "ALLIBOT_VIDEO": "0"}
        self.slots = Slots(emulator["clock"])
        self.host: subprocess.Popen | None = None
        self.log = (self.out / "hosts.log").open("a")

    def sim_s(self) -> float:
        """The emulator's time, read without attaching to its clock."""
        return self.slots[Slot.SIM_US] / 1e6

    def host_holds_robot(self) -> bool:
        """The host is on the emulator's clock and has written to the robot (its HELLO, which
        binds a free robot to its session, is read before the next tick)."""
        assert self.host is not None
        return self.slots[Slot.HOST_PID] == self.host.pid and self.slots[Slot.HOST_WROTE] > 0

    def start_host(self) -> None:
        if self.run_dir.joinpath("result.json").exists():
            command = [f"resume={self.run_dir}"]
            self.resumes += 1
        else:
            command = robot_args(
                self.emulator,
                self.out,
                "optimizer.strategy=sobol",
                "optimizer.max_evaluations=5000",
                "optimizer.repeats=1",
                "optimizer.confirm_repeats=0",
                "tracking.video=false",
            )
        self.log.write(f"--- {time.strftime('%H:%M:%S')} python -m allibot {' '.join(command)}\n")
        self.log.flush()
        self.host = subprocess.Popen(
            [sys.executable, "-m", "allibot", *command],
            cwd=self.out,
            env=self.env,
            stdout=self.log,
            stderr=self.log,
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        )

    def host_running(self) -> bool:
        """The host, restarted (resumed) if it ended on its own (an error exit)."""
        assert self.host is not None
        if self.host.poll() is None:
            return True
        self.log.write(f"--- the host exited with {self.host.returncode}\n")
        self.unexpected_exits.append(self.host.returncode)
        self.start_host()
        return False

    def inject(self, kind: str) -> None:
        fault = {"kind": kind, "sim_s": round(self.sim_s(), 3), "wall_s": round(time.monotonic() - self.t0, 1)}
        if kind in LINK_FAULTS:
            seconds = round(self.rng.uniform(0.3, 3.0), 2)
            fault["seconds"] = seconds
            urllib.request.urlopen(
                f"{self.emulator['http']}/fault?kind={kind}&seconds={seconds}", timeout=30
            ).read()
        elif kind == "second_host":
            args = robot_args(self.emulator, self.out / "second", "mode=evaluate", "tracking.video=false")
            args.remove(f"backend.clock={self.emulator['clock']}")
            second = subprocess.run(
                [sys.executable, str(FLOCK_IGNORED), "--", *args],
                cwd=self.out,
                env=self.env,
                capture_output=True,
                text=True,
                timeout=300,
            )
            fault["exit"], fault["said"] = second.returncode, second.stderr.strip()[-300:]
            self.second_hosts.append((second.returncode, second.stderr.strip()))
        else:
            assert self.host is not None
            self.host.send_signal(signal.SIGINT if kind == "ctrl_c" else signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.host.wait(timeout=300)
            if self.host.poll() is None:
                self.host.kill()
                self.host.wait()
            fault["exit"] = self.host.returncode
            self.start_host()
        self.faults.append(fault)
        with (self.out / "faults.jsonl").open("a") as f:
            f.write(json.dumps(fault) + "\n")

    def run(self) -> None:
        self.t0 = time.monotonic()
        self.start_host()
        next_fault = self.sim_s() + self.rng.expovariate(1 / MEAN_GAP_S)
        kind: str | None = None  # drawn, not yet injected
        while self.sim_s() < 60 * self.args.minutes or len(self.faults) < self.args.min_faults:
            if time.monotonic() - self.t0 > 60 * self.args.wall_minutes:
                print(f"soak_robot: stopped at the wall-time limit, {self.args.wall_minutes:g} min", flush=True)
                break
            time.sleep(0.2)
            if not self.host_running() or self.sim_s() < next_fault:
                continue
            kind = kind or self.rng.choice(KINDS)
            if kind == "second_host" and not self.host_holds_robot():
                continue  # at the next look
            self.inject(kind)
            kind, next_fault = None, self.sim_s() + self.rng.expovariate(1 / MEAN_GAP_S)
        assert self.host is not None
        self.host.send_signal(signal.SIGINT)
        self.host.wait(timeout=600)
        self.wall_s = time.monotonic() - self.t0


def check(soak: Soak) -> tuple[list[str], dict]:
    """What failed, and the counts for the table."""
    problems: list[str] = []
    if not (soak.run_dir / "result.json").exists():
        return [f"the host never wrote {soak.run_dir / 'result.json'} (see {soak.out / 'hosts.log'})"], {}
    record = json.loads((soak.run_dir / "result.json").read_text())
    trials = record["trials"]
    indices = [t["index"] for t in trials]
    lost = sorted(set(range(1, max(indices, default=0) + 1)) - set(indices))  # 0 is the baseline
    repeated = [i for i, n in Counter(indices).items() if n > 1]
    if lost or repeated:
        problems.append(f"trial indices lost {lost}, repeated {repeated}")
    statuses = Counter(t["status"] for t in trials)
    for t in trials:
        if t["status"] == "completed" and not t["speeds_cm_s"]:
            problems.append(f"trial {t['index']} completed without a speed")
        if t["status"] == "running":
            problems.append(f"trial {t['index']} left running")
    retried = sum(len(p["retried_reasons"]) for p in [record["baseline"], *trials])
    measured = sum(len(p["episode_statuses"]) for p in [record["baseline"], *trials])
    abandoned = statuses.get("abandoned", 0)
    with urllib.request.urlopen(f"{soak.emulator['http']}/truth", timeout=30) as reply:
        truth = json.loads(reply.read())
    (soak.out / "truth.json").write_text(json.dumps(truth, indent=1))  # for a failed check's post-mortem
    runs = truth["runs"]
    # Every run the robot made: measured, retried after a fault, or cut short by an interrupt.
    interrupts = sum(f["kind"] in ("ctrl_c", "kill_9") for f in soak.faults) + 1  # + the final Ctrl-C
    if not measured + retried <= len(runs) <= measured + retried + interrupts:
        problems.append(f"the robot made {len(runs)} runs, the record has {measured} measured + {retried} retried")
    for point in [record["baseline"], *trials]:
        why = point["retried_reasons"] + (
            [point["reason"]] if point.get("status") in ("failed", "abandoned") else []
        )
        unexplained = [w for w in why if not any(cause in w for cause in FAULT_REASONS)]
        if unexplained:
            problems.append(f"trial {point.get('index', 0)} failed with no fault's reason: {unexplained}")
    if soak.unexpected_exits:
        problems.append(f"the host exited on its own with {soak.unexpected_exits}")
    two_hosts = [r for r in runs if len(r.get("sessions", [])) > 1]
    if two_hosts:
        problems.append(f"{len(two_hosts)} runs were driven by two hosts")
    for code, said in soak.second_hosts:
        if (
            code != 2
            or len(said.splitlines()) != 1
            or IN_USE not in said
            and "in use by another program" not in said
        ):
            problems.append(f"a second host was not refused in one line: exit {code}: {said[-200:]}")
    problems += mlflow_mismatches(soak.out, record)
    counts = {
        "trials": len(trials),
        "completed": statuses.get("completed", 0),
        "failed": statuses.get("failed", 0),
        "abandoned": abandoned,
        "retried runs": retried,
        "lost": len(lost),
        "repeated": len(repeated),
        "robot runs": len(runs),
    }
    return problems, counts


def mlflow_mismatches(out: Path, record: dict) -> list[str]:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{out / 'outputs' / 'mlflow.db'}")
    found = {
        r.info.run_id: r
        for r in client.search_runs([client.get_experiment_by_name("allibot").experiment_id], max_results=10000)
    }
    problems = []
    status = {"completed": ("FINISHED",), "failed": ("FAILED", "FINISHED"), "abandoned": ("KILLED",)}
    for trial in record["trials"]:
        run = found.get(trial.get("mlflow_run_id") or "")
        if run is None:
            problems.append(f"trial {trial['index']} ({trial['status']}) is not in MLflow")
            continue
        if run.info.status not in status.get(trial["status"], ()):
            problems.append(f"trial {trial['index']} is {trial['status']}, its MLflow run {run.info.status}")
        if trial["status"] == "completed" and run.data.metrics.get("speed_cm_s") != trial["speeds_cm_s"][-1]:
            problems.append(f"trial {trial['index']}: MLflow's speed is not the record's")
    return problems


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="simulated minutes")
    parser.add_argument("--min-faults", type=int, default=100)
    parser.add_argument("--wall-minutes", type=float, default=180.0, help="stop here at the latest (wall minutes)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--firmware", choices=("mirror", "avr"), default="avr")
    parser.add_argument("--hogs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "soak")
    args = parser.parse_args()
    args.out = args.out.resolve()
    if args.out.exists() and any(args.out.iterdir()):
        raise SystemExit(f"soak_robot: --out {args.out} is not empty; allowed: a new or empty folder")
    args.out.mkdir(parents=True, exist_ok=True)
    with cpu_hogs(args.hogs), emulator_process(args.out, args.firmware, GOAL, speed=0) as emulator:
        soak = Soak(args, emulator)
        soak.run()
        problems, counts = check(soak)
    kinds = Counter(f["kind"] for f in soak.faults)
    print(f"soak: {args.firmware} firmware, {args.hogs} CPU hogs, seed {args.seed}")
    print("| faults injected | " + " | ".join(KINDS) + " | all |")
    print("|---" * (len(KINDS) + 2) + "|")
    print("| count | " + " | ".join(str(kinds.get(k, 0)) for k in KINDS) + f" | {len(soak.faults)} |")
    print()
    print("| " + " | ".join(counts) + " | resumes | simulated min | wall min |")
    print("|---" * (len(counts) + 3) + "|")
    cells = [str(v) for v in counts.values()] + [
        str(soak.resumes),
        f"{soak.sim_s() / 60:.1f}",
        f"{soak.wall_s / 60:.1f}",
    ]
    print("| " + " | ".join(cells) + " |")
    for problem in problems:
        print(f"soak_robot: FAILED: {problem}")
    print("soak_robot: every check passed" if not problems else f"soak_robot: {len(problems)} checks failed")
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
