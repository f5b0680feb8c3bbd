"""Episode loop speed against each engine's raw stepping on the same model, and CLI start-up.

    python benchmarks/bench_episode.py [--episodes 3]

For every simulation backend, in one run: the whole episode loop (gait + guidance + servo
model + Python) in physics steps/s and real-time factor, and the same motion replayed
(the episode's servo setpoints, tick by tick) by a bare loop of engine step calls; their
ratio is the cost of everything that is not physics. MuJoCo also gets the physical limit,
C ``mj_step(nstep=...)`` with no Python between steps: once per tick on the same motion,
and in one call for as many steps as the episodes took (the robot standing, ``held``). The
episode/C ratios are what issue 17 asks to be >= 0.85. Then the wall time of
``python -m allibot --help``. Figures, not assertions: compare ratios within one run, on a
machine nothing else is using.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import pybullet

from allibot.config import load_config
from allibot.env.episode import run_episode, steering_for
from allibot.env.experiment import Experiment

ROOT = Path(__file__).resolve().parents[1]


def record_episode(exp: Experiment, seed: int) -> tuple[list, float, float]:
    """Run one episode, keeping each tick's servo setpoints; returns them, simulated and wall time."""
    backend, ticks = exp.backend, []
    params = exp.baseline_params
    steering = steering_for(exp.cfg.guidance, exp.cfg.robot, params)
    start = time.perf_counter()
    result = run_episode(
        backend,
        exp.gait,
        params,
        steering,
        exp.task,
        seed=seed,
        on_tick=lambda _: ticks.append(backend.tracked_rad),
    )
    wall = time.perf_counter() - start
    return ticks, result.travel_time_s, wall


def replay_mujoco(backend, ticks: list, steps_per_tick: int) -> None:
    model, data, actuators = backend.model, backend.data, backend.actuator_ids
    for setpoint in ticks:
        data.ctrl[actuators] = setpoint
        for _ in range(steps_per_tick):
            mujoco.mj_step(model, data)


def replay_mujoco_nstep(backend, ticks: list, steps_per_tick: int) -> None:
    """The same motion, one C call of ``steps_per_tick`` steps per tick."""
    model, data, actuators = backend.model, backend.data, backend.actuator_ids
    for setpoint in ticks:
        data.ctrl[actuators] = setpoint
        mujoco.mj_step(model, data, nstep=steps_per_tick)


def held_mujoco(backend, steps: int) -> float:
    """Wall time of ``steps`` steps in one C call, the robot standing at its start."""
    backend.reset(0)
    start = time.perf_counter()
    mujoco.mj_step(backend.model, backend.data, nstep=steps)
    return time.perf_counter() - start


def replay_pybullet(backend, ticks: list, steps_per_tick: int) -> None:
    for setpoint in ticks:
        backend.command_servos(setpoint)
        for _ in range(steps_per_tick):
            pybullet.stepSimulation(physicsClientId=backend.client)


REPLAY = {"mujoco": replay_mujoco, "pybullet": replay_pybullet}


def measure(name: str, episodes: int) -> None:
    exp = Experiment.of(load_config(["mode=evaluate", f"backend={name}", "optimizer.workers=1"]))
    dt = float(exp.cfg.backend.timestep)
    steps_per_tick = round(1 / exp.task.control_hz / dt)
    sim_time = wall = raw_wall = nstep_wall = 0.0
    steps = 0
    for seed in range(episodes):
        ticks, seed_sim, seed_wall = record_episode(exp, seed)
        sim_time, wall = sim_time + seed_sim, wall + seed_wall
        exp.backend.reset(seed)
        start = time.perf_counter()
        REPLAY[name](exp.backend, ticks, steps_per_tick)
        raw_wall += time.perf_counter() - start
        if name == "mujoco":
            exp.backend.reset(seed)
            start = time.perf_counter()
            replay_mujoco_nstep(exp.backend, ticks, steps_per_tick)
            nstep_wall += time.perf_counter() - start
        steps += len(ticks) * steps_per_tick
    held_wall = held_mujoco(exp.backend, steps) if name == "mujoco" else 0.0
    exp.close()
    episode_rate, raw_rate = sim_time / dt / wall, steps / raw_wall
    print(
        f"{name:9s} timestep {dt * 1000:.0f} ms | raw engine loop {raw_rate:8.0f} steps/s "
        f"({raw_rate * dt:5.1f}x real time) | episode loop {episode_rate:8.0f} steps/s "
        f"({episode_rate * dt:5.1f}x real time) | episode/raw {episode_rate / raw_rate:4.2f}"
    )
    if name == "mujoco":
        for label, c_wall in (
            (f"C mj_step(nstep={steps_per_tick}) per tick", nstep_wall),
            ("C mj_step(nstep=all), held", held_wall),
        ):
            c_rate = steps / c_wall
            print(
                f"{'':9s} {label:33s} {c_rate:8.0f} steps/s ({c_rate * dt:5.1f}x real time) "
                f"| episode/C {episode_rate / c_rate:4.2f}"
            )


def help_wall_time(repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "allibot", "--help"],
            cwd=ROOT,
            capture_output=True,
            check=True,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
        )
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--backends", nargs="+", default=list(REPLAY))
    args = parser.parse_args()
    print(f"{args.episodes} episodes each, default task (rough, 0 deg, baseline trot)")
    for name in args.backends:
        measure(name, args.episodes)
    print(f"python -m allibot --help: {help_wall_time():.2f} s")


if __name__ == "__main__":
    main()
