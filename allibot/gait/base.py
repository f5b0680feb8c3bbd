"""What every gait produces, and the steering offsets it consumes."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

PERIOD = "T"  # every gait's period, s
# The joints whose collision-free limits bound a gait's angles (the robot's hip_limit_deg,
# knee_limit_deg and body_joint_limit_deg).
HIP, KNEE, BODY = "hip", "knee", "body"
N_BODY = 4  # body yaw joints, head to tail: head, torso, tail 2, tail 1
# Knee lift sign per leg (1 front-left, 2 front-right, 3 rear-left, 4 rear-right): left knees positive.
SIDE_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


@dataclass(frozen=True)
class SteeringOffsets:
    """Guidance output (degrees): γ_B added to every body joint, γ_L to every hip."""

    body: float = 0.0
    leg: float = 0.0


@dataclass(frozen=True)
class JointTargets:
    """Commanded angles θ = [θ_B1..4, θ_H1..4, θ_K1..4] in degrees."""

    body: np.ndarray
    hip: np.ndarray
    knee: np.ndarray

    def as_degrees(self) -> np.ndarray:
        return np.concatenate([self.body, self.hip, self.knee])


class Gait(ABC):
    """A periodic joint-curve generator. Stateless: the same inputs give the same targets.

    **Configured by** ``conf/gait/<name>.yaml``: ``gait.pattern._target_`` names the class
    (built without arguments), ``gait.params`` the baseline values of ``param_names`` and
    ``gait.search_space`` the ranges the optimizer tunes (``allibot/gait/checks.py`` refuses
    names not in ``param_names`` and angles past the joint limit ``angles`` names).

    **Units**: angles in degrees, ``T`` (``PERIOD``) in s, phases in cycles; ``targets``
    returns degrees, which the backend clips to the joint limits and slews to the servo's
    speed. A gait never ends a run: the episode does (docs/episode.md).

    **Override points**: a subclass sets ``name``, ``param_names`` and ``angles`` and
    implements ``targets``. Only ``trot`` and ``anguilliform`` run on the robot, whose
    firmware has its own copy of each (``backend=robot``).
    """

    #: the gait's name (conf/gait/<name>.yaml; the firmware knows the same two)
    name: str = "gait"
    #: parameter names this gait reads from ``gait.params``
    param_names: tuple[str, ...] = ()
    #: its angles (degrees, >= 0), each with the joint whose limit bounds it (None: no joint's)
    angles: Mapping[str, str | None] = {}

    @abstractmethod
    def targets(self, t: float, params: Mapping[str, float], offsets: SteeringOffsets) -> JointTargets:
        """Joint targets at time ``t`` (s) since the gait started."""

    @staticmethod
    def phase(t: float, period: float) -> float:
        """Time within the current cycle, in [0, T)."""
        return t % period
