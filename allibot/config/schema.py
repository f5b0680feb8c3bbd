"""Typed schemas behind every config group, registered in Hydra's ConfigStore.

Each YAML file in ``conf/<group>/`` starts from the schema registered here as
``<group>/base_<name>`` so that Hydra type-checks overrides (``slope=abc`` is refused
while composing) and unknown keys are rejected. The dataclasses hold every default; a
YAML file says only what differs. Those a lower layer is built from live beside it and
are registered here: the backends' and the terrain's in ``allibot.backends.config``, the
water's in ``allibot.physics.water``.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, OmegaConf

from allibot.backends.config import (
    BackendConfig,
    MujocoBackendConfig,
    PybulletBackendConfig,
    RobotBackendConfig,
    TerrainConfig,
)
from allibot.record.results import Header
from allibot.robot.servo import ServoConfig


@dataclass
class BoxLinkConfig:
    """One rigid body link of the spine, a box; head to tail order."""

    name: str = MISSING
    length: float = MISSING  # m, along the body
    width: float = MISSING  # m, across the body
    height: float = MISSING  # m
    mass: float = MISSING  # kg, servo included
    wheels: list[float] = field(default_factory=list)  # lateral offsets (m) of passive wheels under it


@dataclass
class LegConfig:
    thigh_length: float = MISSING  # m, hip to knee, pointing sideways
    shank_length: float = MISSING  # m, knee to foot centre, pointing down at knee = 0
    thigh_mass: float = MISSING  # kg, knee servo included
    shank_mass: float = MISSING  # kg
    foot_radius: float = MISSING  # m, rubber foot sphere
    foot_mass: float = MISSING  # kg
    foot_preload: float = MISSING  # m the foot would sink below the wheel plane at knee = 0
    hip_limit_deg: float = MISSING  # collision-free |hip| (A_H max)
    knee_limit_deg: float = MISSING  # collision-free |knee| (A_K max)
    foot_grip: float = 1.0  # the feet's friction is the floor's times this (worn, dusty rubber < 1)
    front_hip_offset: float = MISSING  # m, hip position from the front torso centre, forward positive
    rear_hip_offset: float = MISSING  # m, hip position from the rear torso centre, forward positive


@dataclass
class WheelConfig:
    radius: float = MISSING
    mass: float = MISSING
    axle_damping: float = MISSING  # N·m·s/rad


@dataclass
class MarkerConfig:
    link: str = MISSING
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0])  # m, on top of the link, (x, y)
    color: str = MISSING


@dataclass
class RobotConfig:
    name: str = MISSING
    links: list[BoxLinkConfig] = MISSING
    joint_gap: float = MISSING  # m between consecutive links
    body_joint_limit_deg: float = MISSING  # collision-free |body joint| (A_B max)
    leg: LegConfig = field(default_factory=LegConfig)
    wheel: WheelConfig = field(default_factory=WheelConfig)
    servo: ServoConfig = field(default_factory=ServoConfig)
    mass_scale: float = 1.0  # every link, leg and wheel mass times this (cables, screws, glue, a wet skin)
    red_marker: MarkerConfig = field(default_factory=MarkerConfig)
    green_marker: MarkerConfig = field(default_factory=MarkerConfig)


@dataclass
class GaitConfig:
    name: str = MISSING
    pattern: dict[str, Any] = MISSING  # {_target_: ...}, the joint-curve generator
    params: dict[str, float] = MISSING  # hand-tuned / fixed values (the baseline)
    search_space: dict[str, list[float]] = MISSING  # tuned name -> [low, high]


# The option sets. OmegaConf matches a value to a member by name, so each name is its value;
# allibot/optim/ gives each its meaning.
class Mode(StrEnum):
    optimize = "optimize"
    evaluate = "evaluate"
    calibrate = "calibrate"


class Strategy(StrEnum):
    """bo: K_S Sobol points then the GP; sobol / random: the comparison baselines."""

    bo = "bo"
    sobol = "sobol"
    random = "random"


class Acquisition(StrEnum):
    ei_plus = "ei_plus"
    ei_per_second_plus = "ei_per_second_plus"
    ei = "ei"
    nei = "nei"
    ucb = "ucb"
    pi = "pi"


class Incumbent(StrEnum):
    """EI's incumbent: the best observed mean (the default), or the best posterior mean at the
    sampled points (MATLAB's, ``optimizer=matlab``); docs/optimizer.md, "Incumbent"."""

    posterior_mean = "posterior_mean"
    observed = "observed"


class LengthscalePrior(StrEnum):
    """The GP's length-scale prior, in the unit box: BoTorch's, whose median grows with √d
    (Hvarfner et al. 2024), or one whose mode is the box's width whatever d (Optuna's GP's)."""

    dimension_scaled = "dimension_scaled"
    unit = "unit"


class NoiseModel(StrEnum):
    """One homoscedastic noise level fitted (MATLAB's), or each point's standard error."""

    fitted = "fitted"
    measured = "measured"


class Transfer(StrEnum):
    """How ``optimizer.prior`` informs the robot's GP (docs/transfer.md): as its mean (the
    prior's landscape, weighted), or as the second task of one multi-task GP."""

    prior_mean = "prior_mean"
    mtgp = "mtgp"


class Objective(StrEnum):
    """The mean speed (maximized) and the electrical cost of transport (minimized)."""

    speed = "speed"
    cost_of_transport = "cost_of_transport"


class Context(StrEnum):
    """What a contextual optimization observes per trial."""

    slope = "slope"


class Undetermined(StrEnum):
    """What ``calibrated.yaml`` carries for a key the measurements do not determine: its
    configured value, or the value the fit happened to end at (docs/calibration.md)."""

    nominal = "nominal"
    fitted = "fitted"


@dataclass
class OptimizerConfig:
    """The thesis's bayesopt settings (6.3-6.4) and how a point is measured; docs/optimizer.md."""

    name: str = "ei_plus"
    strategy: Strategy = Strategy.bo
    max_evaluations: int = 15  # K_E, seed points included
    seed_points: int = 3  # K_S
    acquisition: Acquisition = Acquisition.ei_plus  # K_A
    deterministic: bool = False  # K_D
    repeats: int = 3  # valid runs averaged per point
    max_retries: int = 2  # re-runs of a failed run (blow-up, lost link) before the point counts as failed
    confirm_repeats: int = 3  # fresh runs at the recommended point at the end; 0 skips them
    workers: int = 0  # a point's repeats at once on this many engines; 0: 1.5 per core of this job's share
    exploration_ratio: float = 0.5  # EI-plus over-exploitation threshold t_σ
    incumbent: Incumbent = Incumbent.observed
    lengthscale_prior: LengthscalePrior = LengthscalePrior.dimension_scaled
    signal_variance_rate: float = 0.15  # the rate of the signal variance's Gamma(2, rate) prior
    noise: NoiseModel = NoiseModel.fitted
    # Earlier optimizations (run dirs or MLflow run ids, one or a list) whose points inform the GP:
    # its mean is their landscape, weighted by what this run's points say (docs/optimizer.md).
    # A string or a list of them (plain containers in the typed config).
    prior: Any = None
    # K_S with a prior: it says where to look; one Sobol point gives the choice between the
    # prior's GP and a cold one (leave-one-out) a second point to go on.
    prior_seed_points: int = 1
    transfer: Transfer = Transfer.prior_mean  # the model that carries the prior (docs/transfer.md)
    # What is optimized: [speed] (the thesis), or [speed, cost_of_transport] for the Pareto front
    # of fast and frugal gaits (docs/optimizer.md, "Multi-objective").
    objectives: list[Objective] = field(default_factory=lambda: [Objective.speed])
    # The front's bounds (Ax's objective thresholds, both or neither; multi-objective only): gaits
    # slower or costlier than these are outside the region the optimizer searches and reports.
    min_speed_cm_s: float | None = None
    max_cost_of_transport: float | None = None
    # One model across a context the optimizer observes but does not choose (docs/optimizer.md,
    # "Context"): null (one optimization per slope, the thesis's way) or slope: the GP is then
    # over (gait, slope) and each trial runs at the schedule's next slope.
    context: Context | None = None
    context_range: list[float] = field(default_factory=lambda: [-5.0, 5.0])  # [low, high], degrees
    # The slopes the trials run at, in turn (round-robin); null: every whole degree of the range, ascending.
    context_schedule: list[float] | None = None


@dataclass
class GuidanceConfig:
    kp_body: float = 1.0  # deg of body offset per deg of error
    kd_body: float = 0.0  # deg per (deg/s); see docs/episode.md on why the default is P only
    kp_leg: float = 0.5
    kd_leg: float = 0.0
    saturation_slope: float = 0.1  # per degree, the printed sigmoid's 0.1


@dataclass
class TaskConfig:
    goal_distance_m: float = 1.0
    goal_bearing_deg: float = 0.0  # goal direction from the start, left positive (0 = straight ahead)
    acceptance_radius_m: float = 0.05  # r
    timeout_s: float = 120.0  # simulated seconds
    control_hz: float = 50.0
    arena_half_width_m: float = 0.6  # beyond this lateral distance from the course the run ends
    flip_tilt_deg: float = 60.0  # body tilt that counts as flipped


@dataclass
class TrackingConfig:
    uri: str | None = None  # MLflow tracking URI (conf/config.yaml: the sqlite store outputs/mlflow.db)
    experiment: str = "allibot"
    live: bool = False  # serve the operator's live page on 127.0.0.1 during an optimization
    live_port: int = 8765  # its port; 0 takes a free one (the run prints the page's address)
    live_camera_fps: float = 5.0  # the page's camera pictures a second of wall time, at most; 0: none
    live_linger_s: float = 60.0  # the page stays up this long after the run ends (Ctrl-C ends it sooner)
    # Videos of the recommended gait and the baseline beside result.json (docs/results.md, "Videos")
    video: bool = True


def default_calibration_parameters() -> dict[str, list[float]]:
    """What a lab would fit first: the feet's grip, the servos' lag and strength, the mass."""
    return {
        "robot.leg.foot_grip": [0.3, 1.5],
        "robot.servo.lag_s": [0.0, 0.2],
        "robot.servo.stall_torque_nm": [0.4, 1.5],
        "robot.mass_scale": [0.8, 1.4],
    }


@dataclass
class CalibrateConfig:
    """``mode=calibrate``: fit physical keys so the simulator predicts measured speeds (docs/calibration.md)."""

    data: str | None = None  # a run dir, a result.json, or a CSV of measured points
    # The keys a calibration may fit, with their ranges; a new one merges in:
    # 'calibrate.parameters={terrain.friction:[0.3,1.5]}'. calibrate.fit picks some (None: all).
    # Open to new keys (``open_to_new_keys``), its bounds numbers of either kind: OmegaConf 2.3
    # refuses an int merged into a new key's list[float] (validate.py checks them instead).
    parameters: dict[str, list[Any]] = field(default_factory=default_calibration_parameters)  # key: [low, high]
    fit: list[str] | None = None
    evaluations: int = 24  # simulator fits tried (Ax trials), initial Sobol points included
    seed_points: int = 8  # of them, Sobol
    hold_out: float = 0.0  # points kept out of the fit and scored: a count (>= 1) or a fraction (< 1)
    workers: int = 0  # processes simulating the measured points; 0: one per core
    # After the fit, the loss of each fitted key at this many values across its range (both bounds
    # included), the others held at their fitted values; 0: no profile, every key as fitted.
    profile_points: int = 5
    # A value whose loss is within this of the profile's lowest fits the data as well: 0.0025 in
    # msle is a 5 % RMS change in the predicted speeds (docs/calibration.md, "Determined?").
    determined_tolerance: float = 0.0025
    undetermined: Undetermined = Undetermined.nominal  # a key the data do not determine: nominal | fitted


@dataclass
class EvaluateConfig:
    """``mode=evaluate`` of a finished contextual optimization's recommendation (docs/optimizer.md, "Context")."""

    # A run dir of an optimization with optimizer.context=slope: its model recommends the gait at
    # ``slope``, which is then run; null: run gait.params.
    from_run: str | None = None


@dataclass
class AllibotConfig:
    """The composed config, typed: the entry point converts it once and hands each component its sections."""

    mode: Mode = Mode.optimize
    seed: int = 0
    slope: float = 0.0  # degrees, uphill positive
    resume: str | None = None
    calibration: str | None = None  # a calibrated.yaml (mode=calibrate) applied on top of the config
    robot: RobotConfig = MISSING
    terrain: TerrainConfig = MISSING
    gait: GaitConfig = MISSING
    backend: BackendConfig = MISSING
    optimizer: OptimizerConfig = MISSING
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    calibrate: CalibrateConfig = field(default_factory=CalibrateConfig)
    evaluate: EvaluateConfig = field(default_factory=EvaluateConfig)

    def header(self) -> Header:
        """The fields this run's result.json starts with."""
        return Header(str(self.mode), self.backend.name, self.terrain.name, self.slope, self.gait.name, self.seed)


def seed_points_for(max_evaluations: int) -> int:
    """K_S for a K_E as in the thesis's Fig. 6-2: 3 up to K_E = 30, then K_E / 10."""
    return max(3, int(max_evaluations) // 10)


def register_resolvers() -> None:
    """``allibot.launch_dir`` is cached like Hydra's ``now``: a sweep's jobs, wherever a launcher
    runs them, see the folder the command was started in."""
    if not OmegaConf.has_resolver("allibot.seed_points_for"):
        OmegaConf.register_new_resolver("allibot.seed_points_for", seed_points_for)
    if not OmegaConf.has_resolver("allibot.launch_dir"):
        OmegaConf.register_new_resolver("allibot.launch_dir", lambda: os.getcwd(), use_cache=True)


# The mappings a user is told to extend on the command line (docs/calibration.md): Hydra composes
# the config in struct mode, where a merged dict override may not add a key.
OPEN_MAPPINGS = ("calibrate.parameters",)


def base_config() -> Any:
    """``AllibotConfig`` as the node Hydra composes on, each of ``OPEN_MAPPINGS`` open to new keys
    (a child's own struct flag wins over the one Hydra sets on the root)."""
    node = OmegaConf.structured(AllibotConfig)
    for key in OPEN_MAPPINGS:
        OmegaConf.set_struct(OmegaConf.select(node, key), False)
    return node


@functools.cache
def register_configs() -> None:
    """The schemas into Hydra's ConfigStore, and the resolvers: once a process, since the store
    and the resolvers are the process's own (each store converts a dataclass again)."""
    register_resolvers()
    cs = ConfigStore.instance()
    cs.store(name="base_config", node=base_config())
    cs.store(group="robot", name="base_robot", node=RobotConfig)
    cs.store(group="terrain", name="base_terrain", node=TerrainConfig)
    cs.store(group="gait", name="base_gait", node=GaitConfig)
    cs.store(group="backend", name="base_mujoco", node=MujocoBackendConfig)
    cs.store(group="backend", name="base_pybullet", node=PybulletBackendConfig)
    cs.store(group="backend", name="base_robot", node=RobotBackendConfig)
    cs.store(group="optimizer", name="base_optimizer", node=OptimizerConfig)
