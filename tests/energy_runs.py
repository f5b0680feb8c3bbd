"""Short runs and the hand-computed figures the energy tests compare them with.

Every expected value here is computed from the config's constants, never from the code that
meters the energy (``allibot/physics/energy.py``) or builds the robot (``allibot/robot``).
"""

from __future__ import annotations

from allibot.config.schema import AllibotConfig
from allibot.env.episode import EpisodeResult, run_episode, steering_for
from allibot.env.experiment import Experiment
from tests.faults import FAULTS, with_fault

G = 9.81  # m/s², standard gravity (the cost of transport's weight)


def short_run(cfg: AllibotConfig, seed: int = 0) -> EpisodeResult:
    """One run of ``gait.params`` under ``cfg`` (make it short with ``task.timeout_s``)."""
    experiment = Experiment.of(cfg, workers=1)
    try:
        point = experiment.evaluate_point(experiment.baseline_params, repeats=1, point=seed)
    finally:
        experiment.close()
    return point.episodes[0]


def run_with_fault(cfg: AllibotConfig, fault: str) -> EpisodeResult:
    """One run of ``gait.params`` with a fault of ``tests/faults.py`` injected 1 s in."""
    experiment = Experiment.of(cfg, workers=1)
    try:
        backend = with_fault(experiment.backend, FAULTS[fault][cfg.backend.name])
        params = experiment.baseline_params
        steering = steering_for(cfg.guidance, cfg.robot, params)
        return run_episode(backend, experiment.gait, params, steering, experiment.task, seed=0)
    finally:
        experiment.close()


def servo_count(cfg: AllibotConfig) -> int:
    """4 body joints between 5 links, a hip and a knee on each of 4 legs."""
    return (len(cfg.robot.links) - 1) + 2 * 4


def idle_energy_j(cfg: AllibotConfig, seconds: float) -> float:
    """Every servo drawing its idle current from the supply for ``seconds``."""
    servo = cfg.robot.servo
    return servo_count(cfg) * servo.supply_voltage_v * servo.idle_current_a * seconds


def robot_mass_kg(cfg: AllibotConfig) -> float:
    """The links, four legs (thigh, shank, foot) and every wheel, times ``robot.mass_scale``."""
    robot = cfg.robot
    links = sum(link.mass for link in robot.links)
    legs = 4 * (robot.leg.thigh_mass + robot.leg.shank_mass + robot.leg.foot_mass)
    wheels = sum(len(link.wheels) for link in robot.links) * robot.wheel.mass
    return (links + legs + wheels) * robot.mass_scale
