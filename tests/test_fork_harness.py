"""The forked processes the CLI tests run in behave as new interpreters do (tests/fork_server.py).

Each case runs one small script both ways, forked and as ``python`` in a new process, and
compares what a test can see: exit code, stdout, stderr, the folder and environment it ran in.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest

from tests.allibot_cli import _env, python, with_ctrl_c

CASES = {
    "prints and exits 0": "import sys; print('out'); print('err', file=sys.stderr)",
    "sees its argv, folder and environment": (
        "import os, sys; print(sys.argv[1:], os.getcwd(), os.environ.get('ALLIBOT_PROBE'))\n"
        "print(sys.path[0] == os.path.dirname(os.path.abspath(sys.argv[0])))"
    ),
    "exit code 2": "import sys; print('refused', file=sys.stderr); sys.exit(2)",
    "a string exit": "import sys; sys.exit('a message')",
    "an uncaught exception": "print('before', flush=True); raise ValueError('boom')",
    "killed by SIGKILL": "import os, signal; print('partial', flush=True); os.kill(os.getpid(), signal.SIGKILL)",
    "an uncaught Ctrl-C": "import os, signal; os.kill(os.getpid(), signal.SIGINT)",
    "buffered output is flushed at exit": "import sys; sys.stdout.write('no newline')",
    "an exit handler runs": "import atexit; atexit.register(print, 'handler ran')",
    "a non-daemon thread is joined": (
        "import threading, time; threading.Thread(target=lambda: (time.sleep(0.2), print('thread done'))).start()"
    ),
    "stdin is empty": "import sys; print(repr(sys.stdin.read()))",
}


def _comparable(out: subprocess.CompletedProcess, folder) -> tuple:
    last = out.stderr.strip().splitlines()[-1:] if "Traceback" in out.stderr else out.stderr
    return out.returncode, out.stdout.replace(str(folder), "<folder>"), last


@pytest.mark.parametrize("name", CASES)
def test_a_forked_command_is_seen_as_a_new_interpreter(tmp_path, name):
    script = tmp_path / "probe.py"
    script.write_text(textwrap.dedent(CASES[name]) + "\n")
    env = {**_env(), "ALLIBOT_PROBE": name}
    forked = python(str(script), "a", "b c", cwd=tmp_path, env=env)
    spawned = subprocess.run(
        [sys.executable, str(script), "a", "b c"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=60,
        preexec_fn=with_ctrl_c,  # as a user's shell starts it (the forked one has Ctrl-C's default too)
    )
    assert _comparable(forked, tmp_path) == _comparable(spawned, tmp_path)


def test_a_forked_module_runs_from_the_callers_folder(tmp_path):
    (tmp_path / "probe_module.py").write_text("import os, sys; print(os.getcwd(), sys.argv[1:])\n")
    out = python("-m", "probe_module", "x", cwd=tmp_path)
    assert (out.returncode, out.stdout) == (0, f"{tmp_path} ['x']\n")


def test_a_forked_command_that_outlives_its_timeout_is_killed(tmp_path):
    script = tmp_path / "sleeps.py"
    script.write_text(
        "import os, pathlib, time; pathlib.Path('pid').write_text(str(os.getpid())); time.sleep(600)\n"
    )
    with pytest.raises(subprocess.TimeoutExpired):
        python(str(script), cwd=tmp_path, timeout=5)
    pid = int((tmp_path / "pid").read_text())
    while os.path.exists(f"/proc/{pid}"):  # killed, then reaped by the server
        time.sleep(0.05)


def test_the_switch_spawns_a_new_interpreter(tmp_path, monkeypatch):
    monkeypatch.setenv("ALLIBOT_TEST_FORK", "0")
    out = python("-c", "import sys; print('torch' in sys.modules)", cwd=tmp_path)
    assert (out.returncode, out.stdout) == (0, "False\n")
    assert os.environ["ALLIBOT_TEST_FORK"] == "0"
