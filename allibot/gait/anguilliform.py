"""Anguilliform swimming (thesis 5.7): a body wave only, the legs tucked in against drag."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from allibot.gait.base import BODY, SIDE_SIGN, Gait, JointTargets, SteeringOffsets
from allibot.gait.trot import body_wave


class AnguilliformGait(Gait):
    """Travelling wave along the four body joints; steering through γ_B only (``gait=anguilliform``).

    **Parameters** (``gait.params``): ``A_B`` body-joint amplitude (deg), ``T`` period (s),
    ``phase_lag`` Δφ between body joints (cycles), ``tuck_hip`` and ``tuck_knee`` the legs'
    fixed angles, swept back against drag (deg).

    ``phase_lag`` > 0 with eq. 5's ``+`` sign makes each joint lead the one in front of it
    by 2πΔφ, i.e. the wave runs from tail to head along joints indexed head to tail; the
    gait negates it so the wave runs head to tail, the direction that swims forward.
    """

    name = "anguilliform"
    param_names = ("A_B", "T", "phase_lag", "tuck_hip", "tuck_knee")
    angles = {"A_B": BODY, "tuck_hip": None, "tuck_knee": None}

    def targets(self, t: float, params: Mapping[str, float], offsets: SteeringOffsets) -> JointTargets:
        body = body_wave(t, params["A_B"], params["T"], -params["phase_lag"], 0.0) + offsets.body
        # Positive hip swings a left foot backwards, negative a right one: legs swept back.
        hip = params["tuck_hip"] * np.array([1.0, -1.0, 1.0, -1.0])
        knee = SIDE_SIGN * params["tuck_knee"]
        return JointTargets(body=body, hip=hip, knee=knee)
