"""Energy in every run: the servos' mechanical work, the electrical estimate, the cost of transport.

Expected values come from the config's constants by hand (``tests/energy_runs.py``), not
from the meter under test.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from allibot.cli.evaluate import run_evaluate
from allibot.physics.energy import ServoElectricalModel, ServoEnergyMeter
from allibot.record.results import load_result, save_result
from tests.allibot_cli import mlflow_runs, run_record
from tests.backend_factory import SIM_BACKENDS
from tests.energy_runs import G, idle_energy_j, robot_mass_kg, run_with_fault, short_run

OLD_RECORDS = Path(__file__).with_name("fixtures") / "f6b5592"
# Zero gait amplitudes and no steering: every joint target stays 0.
STANDING = [*(f"gait.params.{n}=0" for n in ("A_H", "A_K", "A_B")), "guidance.kp_body=0", "guidance.kp_leg=0"]


@pytest.fixture(params=SIM_BACKENDS)
def engine(request):
    return request.param


def test_the_meter_counts_positive_power_and_the_current_of_every_torque():
    # Two servos, four steps of 0.5 s: servo 0 pushes 1 N·m forwards at +2 rad/s, then is
    # back-driven (-2 rad/s); servo 1 holds 0.5 N·m without moving.
    torque = np.array([[1.0, 0.5], [1.0, 0.5], [1.0, -0.5], [1.0, -0.5]])
    velocity = np.array([[2.0, 0.0], [2.0, 0.0], [-2.0, 0.0], [-2.0, 0.0]])
    model = ServoElectricalModel(supply_voltage_v=6.0, idle_current_a=0.1, torque_constant_nm_per_a=0.5)
    meter = ServoEnergyMeter(model, servos=2)
    meter.add(torque, velocity, 0.5)
    reading = meter.reading()
    assert reading.mechanical_work_j == pytest.approx(1.0 * 2.0 * 0.5 * 2)  # the two forward steps only
    # Servo 0: 0.1 + 1/0.5 = 2.1 A, servo 1: 0.1 + 0.5/0.5 = 1.1 A, for 2 s at 6 V.
    assert reading.electrical_energy_j == pytest.approx(6.0 * (2.1 + 1.1) * 2.0)
    meter.reset()
    assert meter.reading().mechanical_work_j == 0.0 and meter.reading().electrical_energy_j == 0.0


def test_the_torque_constant_makes_a_stalled_servo_draw_its_stall_current(compose):
    servo = compose().robot.servo
    model = ServoElectricalModel.of(servo)
    current = model.idle_current_a + servo.stall_torque_nm / model.torque_constant_nm_per_a
    assert current == pytest.approx(servo.stall_current_a)


def test_more_amplitude_at_the_same_period_costs_more_work(compose, engine):
    def run(amplitude: float):
        amplitudes = [f"gait.params.{name}={amplitude}" for name in ("A_H", "A_K", "A_B")]
        return short_run(compose(f"backend={engine}", *amplitudes, "gait.params.T=3", "task.timeout_s=3"))

    small, large = run(10.0), run(25.0)
    assert small.status == large.status == "timeout"  # 3 s each: the same time spent
    assert large.energy.mechanical_work_j > 1.5 * small.energy.mechanical_work_j > 0
    assert large.energy.electrical_energy_j > small.energy.electrical_energy_j


def test_a_robot_standing_still_costs_only_its_holding(compose, engine):
    cfg = compose(f"backend={engine}", *STANDING, "task.timeout_s=2")
    result = short_run(cfg)
    assert result.status == "timeout" and abs(result.displacement_m) < 0.005
    idle = idle_energy_j(cfg, result.travel_time_s)
    assert result.energy.mechanical_work_j < 0.002 * idle  # nothing moves: no work
    assert result.energy.electrical_energy_j >= idle * (1 - 1e-9)
    if engine == "mujoco":
        # At the zero pose every servo axis is unloaded: the body and hip axes are vertical and each
        # foot stands straight below its knee's horizontal axis, so holding takes no torque and the
        # servos draw their idle current only. (Bullet's motor constraints chatter against the
        # contacts instead, about 0.07 N·m each: docs/backends.md.)
        assert result.energy.electrical_energy_j == pytest.approx(idle, rel=1e-3)
    assert result.cost_of_transport is None  # it went nowhere: no cost of transport, not infinity


def test_the_cost_of_transport_is_the_records_energy_over_its_weight_and_displacement(compose, tmp_path):
    cfg = compose("mode=evaluate", "optimizer.repeats=2", "optimizer.workers=1", "task.timeout_s=4")
    run_evaluate(cfg, tmp_path)
    record = json.loads((tmp_path / "result.json").read_text())
    assert record["robot_mass_kg"] == pytest.approx(robot_mass_kg(cfg))
    for energy, distance, cost in zip(
        record["electrical_energy_j"], record["displacements_m"], record["costs_of_transport"], strict=True
    ):
        assert distance > 0.05 and energy > idle_energy_j(cfg, 4.0)
        assert cost == pytest.approx(energy / (record["robot_mass_kg"] * G * distance))
    assert record["mean_cost_of_transport"] == pytest.approx(np.mean(record["costs_of_transport"]))
    assert record["mean_mechanical_work_j"] == pytest.approx(np.mean(record["mechanical_work_j"]))
    assert record["energy_note"] == ""


def test_a_failed_run_has_no_energy_and_a_flipped_one_has(compose, engine):
    cfg = compose(f"backend={engine}", "task.timeout_s=3")
    failed, flipped = run_with_fault(cfg, "blow_up"), run_with_fault(cfg, "flip")
    assert failed.status == "failed" and flipped.status == "flipped"
    assert failed.energy.mechanical_work_j is None and failed.energy.electrical_energy_j is None
    assert failed.cost_of_transport is None and failed.energy.unmeasured == "the run failed"
    assert flipped.energy.electrical_energy_j > idle_energy_j(cfg, flipped.travel_time_s) * (1 - 1e-9)


@pytest.mark.parametrize("name", ["optimize_result.json", "evaluate_result.json"])
def test_an_old_record_without_energy_loads_with_nulls(tmp_path, name):
    old = json.loads((OLD_RECORDS / name).read_text())
    assert "mechanical_work_j" not in json.dumps(old)
    result = load_result(OLD_RECORDS / name)
    records = [result] if name.startswith("evaluate") else [result.baseline, *result.trials]
    points = [r.measurement for r in records]
    for point in points:
        assert point.mean_mechanical_work_j is None and point.mean_cost_of_transport is None
        assert point.mechanical_work_j == [] and point.robot_mass_kg is None
    save_result(tmp_path / "result.json", result)
    assert load_result(tmp_path / "result.json") == result


def test_an_optimization_records_energy_per_point_on_mlflow_and_in_the_report(tmp_path):
    run_dir = tmp_path / "run"
    record = run_record(
        run_dir,
        "optimizer.max_evaluations=1",
        "optimizer.seed_points=1",
        "optimizer.repeats=2",
        "optimizer.confirm_repeats=0",
        "task.timeout_s=3",
        cwd=tmp_path,
    )
    points = {"baseline": record["baseline"], **{f"trial-{t['index']:03d}": t for t in record["trials"]}}
    _, children = mlflow_runs(tmp_path, record["mlflow_run_id"])
    assert len(children) == len(points) == 2
    for child in children:
        point = points[child.info.run_name.split(" · ")[0]]
        assert len(point["costs_of_transport"]) == 2 and None not in point["costs_of_transport"]
        for key in ("mean_mechanical_work_j", "mean_electrical_energy_j", "mean_cost_of_transport"):
            assert child.data.metrics[key] == pytest.approx(point[key])
    from allibot.report.study import main as report

    report([str(run_dir), "--out", str(tmp_path / "report"), "--no-mlflow"])
    table = (tmp_path / "report" / "report.md").read_text().splitlines()
    header = next(line for line in table if line.startswith("| case |"))
    row = next(line for line in table if line.startswith("| rough +0°"))
    cells = dict(zip(header.split("|"), row.split("|"), strict=True))
    assert float(cells[" baseline CoT "]) == pytest.approx(record["baseline"]["mean_cost_of_transport"], abs=0.005)
    assert float(cells[" tuned CoT "]) == pytest.approx(record["trials"][0]["mean_cost_of_transport"], abs=0.005)
