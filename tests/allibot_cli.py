"""Shared helpers for tests that run allibot as a user does: as a process, then read its record and MLflow."""

from __future__ import annotations

import array
import atexit
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mlflow.tracking import MlflowClient

ROOT = Path(__file__).resolve().parents[1]
CRASH_RUNNER = Path(__file__).with_name("crash_runner.py")
FORK_SERVER = Path(__file__).with_name("fork_server.py")
# Generous: a command that hangs fails the test; a busy machine only makes it slower, not red.
COMMAND_TIMEOUT_S = 1800.0
FORK_SWITCH = "ALLIBOT_TEST_FORK"  # 0: every command in a new interpreter (see ``python``)
# The smallest optimization with every part (seed points, confirmation): for tests about what is around it.
TINY = [
    "optimizer.max_evaluations=2",
    "optimizer.seed_points=2",
    "optimizer.repeats=1",
    "optimizer.confirm_repeats=1",
    "task.goal_distance_m=0.3",
]
# Speed and cost of transport, the Pareto front (docs/optimizer.md, "Multi-objective").
MULTI_OBJECTIVE = ["optimizer.objectives=[speed,cost_of_transport]"]
# Targets of ``crash``: where a run is killed or interrupted.
EVALUATE = "allibot.env.experiment:Experiment.evaluate_point"  # 1st call: the baseline, then one per trial
CLOSE_CHILD = "allibot.tracking.mlflow_tracker:MlflowTracker.finish_child"
HEADER_KEYS = ("mode", "backend", "terrain", "slope_deg", "gait", "seed")  # docs/results.md: every result.json


def with_ctrl_c() -> None:
    """A child's ``preexec_fn``: Ctrl-C's default action, as a terminal's shell starts a command, whoever
    started the tests. A shell's background job (``nohup ... &``) ignores SIGINT, its children inherit
    that, and Python then never raises KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _env() -> dict[str, str]:
    """This checkout's package and Hydra plugins first, whichever checkout is installed."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "plugins")])}


def with_video() -> dict[str, str]:
    """This checkout's environment with videos on (the suite turns them off: tests/conftest.py)."""
    return {**_env(), "ALLIBOT_VIDEO": "1"}


def allibot(*args: str, cwd: Path, timeout: float = COMMAND_TIMEOUT_S) -> subprocess.CompletedProcess:
    """``python -m allibot *args`` in ``cwd``, its output captured (a forked process: see ``python``)."""
    return python("-m", "allibot", *args, cwd=cwd, timeout=timeout)


def python(
    *argv: str, cwd: Path, timeout: float = COMMAND_TIMEOUT_S, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    """``python *argv`` in ``cwd`` with this checkout's environment, stdout and stderr captured.

    The process is forked from tests/fork_server.py, which has the heavy imports done: it is a
    process of its own (argv, folder, environment, streams, exit code, signals) that starts in
    milliseconds. ``ALLIBOT_TEST_FORK=0`` starts a new interpreter instead, as a user's shell does."""
    env = env or _env()
    if os.environ.get(FORK_SWITCH, "1") == "0":
        return subprocess.run(
            [sys.executable, *argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
        )
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err, open(os.devnull) as stdin:
        returncode = _fork_server().run(
            list(argv), cwd, env, (stdin.fileno(), out.fileno(), err.fileno()), timeout
        )
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(
            [sys.executable, *argv], returncode, _text(out.read()), _text(err.read())
        )


def _text(data: bytes) -> str:
    """As ``subprocess.run(text=True)`` decodes (universal newlines)."""
    return data.decode("utf-8", errors="replace").replace("\r\n", "\n").replace("\r", "\n")


class _ForkServer:
    """The client of one tests/fork_server.py, started on first use and ended with this process."""

    def __init__(self) -> None:
        self.folder = tempfile.mkdtemp(prefix="allibot-fork-")
        self.path = os.path.join(self.folder, "socket")
        self.process = subprocess.Popen(
            [sys.executable, str(FORK_SERVER), self.path],
            env=_env(),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
        )
        while not os.path.exists(self.path):  # the server's imports are done when it is there
            assert self.process.poll() is None, f"tests/fork_server.py ended with {self.process.returncode}"
            time.sleep(0.01)
        atexit.register(self.close)

    def run(
        self, argv: list[str], cwd: Path, env: dict[str, str], fds: tuple[int, int, int], timeout: float
    ) -> int:
        """Run ``python *argv`` as a forked child; its return code (``subprocess``'s convention)."""
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as conn:
            conn.connect(self.path)
            request = json.dumps({"argv": argv, "cwd": str(cwd), "env": env}).encode() + b"\n"
            conn.sendmsg([request], [(socket.SOL_SOCKET, socket.SCM_RIGHTS, array.array("i", fds))])
            replies = conn.makefile("rb")
            pid = json.loads(replies.readline())["pid"]
            conn.settimeout(timeout)
            try:
                line = replies.readline()
            except TimeoutError:
                os.kill(pid, signal.SIGKILL)
                raise subprocess.TimeoutExpired(argv, timeout) from None
            return json.loads(line)["returncode"]

    def close(self) -> None:
        self.process.kill()
        self.process.wait()
        shutil.rmtree(self.folder, ignore_errors=True)


_server: _ForkServer | None = None


def _fork_server() -> _ForkServer:
    global _server
    if _server is None or _server.process.poll() is not None:
        _server = _ForkServer()
    return _server


def succeed(*args: str, cwd: Path, timeout: float = COMMAND_TIMEOUT_S) -> subprocess.CompletedProcess:
    """``python -m allibot *args``, which must exit 0 (a failure shows the end of its stderr)."""
    out = allibot(*args, cwd=cwd, timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def run_record(run_dir: Path, *args: str, cwd: Path) -> dict:
    """``python -m allibot *args`` into ``run_dir``, which must exit 0; the record it wrote there."""
    succeed(*args, f"hydra.run.dir={run_dir}", cwd=cwd)
    return read_record(run_dir)


def start(cwd: Path, *args: str) -> subprocess.Popen:
    """``python -m allibot`` in the background."""
    return subprocess.Popen(
        [sys.executable, "-m", "allibot", *args],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def crash(target: str, call: int, action: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``python -m allibot`` with ``action`` (kill | sigint | raise) at the ``call``-th call of ``target``."""
    return python(str(CRASH_RUNNER), target, str(call), action, "--", *args, cwd=cwd)


def assert_refused_in_one_line(tmp_path, override: str, key: str) -> None:
    """Exit 2, one stderr line that starts with the key, no traceback, no run directory."""
    out = allibot(*override.split(), cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"allibot: error: {key}")
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "outputs").exists()  # nothing started


def read_record(run_dir: Path) -> dict:
    return json.loads((run_dir / "result.json").read_text())


def wait_for_record(run_dir: Path, proc: subprocess.Popen, condition, timeout: float = 600.0) -> dict:
    """Poll ``result.json`` until ``condition(record)`` holds; the process must still be alive.

    Generous timeout: a busy machine makes this slower, not red."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            data = read_record(run_dir)
            if condition(data):
                return data
        except (OSError, ValueError):
            pass
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.01)
    raise TimeoutError(f"{run_dir}: the record never met the condition")


def mlflow_runs(store_root: Path, parent_id: str | None = None):
    """Parent and child runs in ``<store_root>/outputs/mlflow.db``; with ``parent_id``, only that optimization."""
    client = MlflowClient(tracking_uri=f"sqlite:///{store_root / 'outputs' / 'mlflow.db'}")
    experiment = client.get_experiment_by_name("allibot")
    found = client.search_runs([experiment.experiment_id], max_results=1000)
    parents = [r for r in found if "mlflow.parentRunId" not in r.data.tags]
    children = [r for r in found if "mlflow.parentRunId" in r.data.tags]
    if parent_id is not None:
        parents = [r for r in parents if r.info.run_id == parent_id]
        children = [r for r in children if r.data.tags["mlflow.parentRunId"] == parent_id]
    return parents, children
