"""``optimizer.workers=0``: how many episodes of a point run at once, from the cores a run may use."""

from __future__ import annotations

import os

import pytest

from allibot.config import load_config
from allibot.env.experiment import workers_for


@pytest.mark.parametrize(("cores", "expected"), [(1, 1), (2, 3), (3, 4), (4, 6)])
def test_mujoco_runs_one_and_a_half_episode_threads_per_core(monkeypatch, cores, expected):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(cores)))
    assert workers_for(load_config(["backend=mujoco"]).backend, 0) == expected


def test_pybullet_an_explicit_count_and_the_robot(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1})
    assert workers_for(load_config(["backend=pybullet"]).backend, 0) == 1  # it holds the GIL while it steps
    assert workers_for(load_config(["backend=mujoco"]).backend, 2) == 2
    assert workers_for(load_config(["backend=robot"]).backend, 2) == 1
