"""The suite's xdist work units (tests/xdist_scopes.py), on the pytest-xdist it was written for."""

from __future__ import annotations

import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

from tests.xdist_scopes import TESTED_XDIST, work_unit

HARDWARE = "tests/test_hardware.py"
SCOPES = Path(__file__).with_name("xdist_scopes.py")


def test_the_hardware_suite_is_split_by_emulator_and_every_other_module_stays_whole():
    assert work_unit(f"{HARDWARE}::test_ctrl_c_sends_estop_first[mirror]") == f"{HARDWARE}[mirror]"
    assert work_unit(f"{HARDWARE}::test_a_fault_fails[avr-drop-2.5-serial link silent]") == f"{HARDWARE}[avr]"
    assert work_unit(f"{HARDWARE}::test_a_port_with_no_robot_is_one_clear_line") == HARDWARE
    assert work_unit("tests/test_resume.py::test_chain[ucb-3]") == "tests/test_resume.py"
    assert work_unit("tests/test_x.py::Group::test_y[avr]") == "tests/test_x.py::Group"


def test_xdist_runs_the_mirror_and_the_avr_tests_on_two_workers_each_on_one(tmp_path):
    """A real two-worker run of a stand-in ``tests/test_hardware.py`` with the suite's hook, on
    the pytest-xdist the scheduler was written for (its override point is not a public API)."""
    assert version("pytest-xdist").startswith(TESTED_XDIST + ".")
    project, seen = tmp_path / "project", tmp_path / "seen"
    (project / "tests").mkdir(parents=True)
    seen.mkdir()
    (project / "conftest.py").write_text(
        "import importlib.util\n"
        f"spec = importlib.util.spec_from_file_location('xdist_scopes', {str(SCOPES)!r})\n"
        "scopes = importlib.util.module_from_spec(spec)\n"
        "spec.loader.exec_module(scopes)\n"
        "pytest_xdist_make_scheduler = scopes.pytest_xdist_make_scheduler\n"
    )
    (project / HARDWARE).write_text(
        "import os, pathlib, pytest\n"
        "@pytest.fixture(scope='module', params=['mirror', 'avr'])\n"  # as test_hardware.py's emulator
        "def emulator(request):\n"
        "    return request.param\n"
        "@pytest.mark.parametrize('n', range(3))\n"
        "def test_where(emulator, n):\n"
        f"    where = pathlib.Path({str(seen)!r}) / f'{{emulator}}-{{n}}'\n"
        "    where.write_text(os.environ['PYTEST_XDIST_WORKER'])\n"
    )
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-n",
            "2",
            "--dist",
            "loadscope",
            HARDWARE,
        ],
        cwd=project,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout[-2000:]
    workers = {kind: {(seen / f"{kind}-{n}").read_text() for n in range(3)} for kind in ("mirror", "avr")}
    assert len(workers["mirror"]) == len(workers["avr"]) == 1, workers
    assert workers["mirror"] != workers["avr"], workers
