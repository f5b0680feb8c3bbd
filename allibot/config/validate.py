"""Semantic checks on a composed config: each failure is one line naming the key and what is allowed."""

from __future__ import annotations

import json
import math
from pathlib import Path
from urllib.parse import urlsplit, urlunsplit

from omegaconf import DictConfig, OmegaConf

from allibot.config.compose import CONF_DIR, compose_config, split_scope
from allibot.config.schema import Mode, NoiseModel, Objective, OptimizerConfig, Strategy, Transfer
from allibot.core.errors import ConfigError
from allibot.gait.base import BODY, HIP, KNEE
from allibot.gait.checks import check_gait, pattern_class
from allibot.record.results import read_mode

SPEED, COST_OF_TRANSPORT = Objective.speed, Objective.cost_of_transport
OBJECTIVES = tuple(Objective)
MAX_SLOPE_DEG = 15.0
# What MLflow can store runs in: its file and database stores, and a tracking server.
TRACKING_SCHEMES = ("sqlite", "postgresql", "mysql", "mssql", "file", "http", "https", "databricks")
# A tracking server's: MLflow's client sends it the user and password from its variables instead.
SERVER_SCHEMES = ("http", "https")


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def validate(cfg: DictConfig) -> None:
    """Raise ``ConfigError`` on the first value no run could use (an option outside its set is
    refused earlier, while composing)."""
    _require(
        abs(cfg.slope) <= MAX_SLOPE_DEG,
        f"slope: {cfg.slope} is out of range; allowed: -{MAX_SLOPE_DEG:g} to {MAX_SLOPE_DEG:g} degrees",
    )
    if cfg.terrain.water is None:
        _require(cfg.terrain.friction > 0, f"terrain.friction: {cfg.terrain.friction} must be > 0")
    else:
        water = cfg.terrain.water
        for key in (
            "density",
            "drag_along",
            "drag_across",
            "drag_vertical",
            "skin_volume_factor",
            "skin_drag_along",
        ):
            _require(water[key] > 0, f"terrain.water.{key}: {water[key]} must be > 0")
        _require(
            water.reactive_mass >= 0,
            f"terrain.water.reactive_mass: {water.reactive_mass} must be >= 0 (0: no reactive force)",
        )
    _validate_gait(cfg)
    _validate_optimizer(cfg.optimizer)
    _validate_context(cfg)
    _validate_resume(cfg)
    _validate_evaluate_from_run(cfg)
    _validate_tracking(cfg.tracking)
    _validate_task(cfg.task)
    _validate_robot(cfg.robot)
    if cfg.mode == Mode.calibrate:
        _validate_calibrate(cfg)


def _validate_gait(cfg: DictConfig) -> None:
    """The gait's own rules (``allibot.gait.checks``), against this robot's joints."""
    gait = cfg.gait
    joint_limits = {
        HIP: cfg.robot.leg.hip_limit_deg,
        KNEE: cfg.robot.leg.knee_limit_deg,
        BODY: cfg.robot.body_joint_limit_deg,
    }
    check_gait(gait.name, pattern_class(gait.pattern._target_), gait.params, gait.search_space, joint_limits)


def _validate_optimizer(opt: DictConfig) -> None:
    _require(opt.exploration_ratio > 0, f"optimizer.exploration_ratio: {opt.exploration_ratio} must be > 0")
    _require(
        opt.signal_variance_rate > 0, f"optimizer.signal_variance_rate: {opt.signal_variance_rate} must be > 0"
    )
    _require(opt.workers >= 0, f"optimizer.workers: {opt.workers} must be >= 0 (0: 1.5 per core on MuJoCo)")
    _require(opt.repeats >= 1, f"optimizer.repeats: {opt.repeats} must be a whole number >= 1")
    _require(opt.max_retries >= 0, f"optimizer.max_retries: {opt.max_retries} must be a whole number >= 0")
    _require(
        opt.confirm_repeats >= 0, f"optimizer.confirm_repeats: {opt.confirm_repeats} must be a whole number >= 0"
    )
    _require(opt.max_evaluations >= 1, f"optimizer.max_evaluations: {opt.max_evaluations} must be >= 1")
    _require(opt.seed_points >= 1, f"optimizer.seed_points: {opt.seed_points} must be >= 1")
    _require(
        opt.seed_points <= opt.max_evaluations or opt.prior is not None,  # with a prior, prior_seed_points
        f"optimizer.seed_points: {opt.seed_points} exceeds optimizer.max_evaluations "
        f"({opt.max_evaluations}); K_S must be <= K_E",
    )
    _validate_prior(opt)
    _validate_objectives(opt)


def _validate_objectives(opt: DictConfig) -> None:
    """``[speed]``, or ``[speed, cost_of_transport]``: the front with qLogNEHVI, on the GP alone."""
    objectives = list(opt.objectives)
    _require(
        objectives in ([SPEED], [SPEED, COST_OF_TRANSPORT]),
        f"optimizer.objectives: [{','.join(objectives)}] is not allowed; allowed: [{SPEED}] or "
        f"[{','.join(OBJECTIVES)}]",
    )
    bounds = ("min_speed_cm_s", "max_cost_of_transport")
    if len(objectives) == 1:
        for key in bounds:
            _require(
                opt[key] is None,
                f"optimizer.{key}: bounds the multi-objective front; needs "
                f"optimizer.objectives=[{','.join(OBJECTIVES)}] (or leave it null)",
            )
        return
    moo = f"with optimizer.objectives=[{','.join(OBJECTIVES)}]"
    _require(opt.strategy == Strategy.bo, f"optimizer.strategy: '{opt.strategy}' {moo}; allowed: bo (the GP)")
    default = OptimizerConfig.acquisition
    _require(
        opt.acquisition == default,
        f"optimizer.acquisition: '{opt.acquisition}' is single-objective; {moo} the GP chooses by "
        f"qLogNEHVI; allowed: {default} (the default, left as it is)",
    )
    _require(opt.prior is None, f"optimizer.prior: models the speed alone; not {moo}")
    given = [key for key in bounds if opt[key] is not None]
    _require(
        len(given) in (0, 2),
        f"optimizer.{given[0] if given else ''}: Ax needs a bound on both objectives or neither; "
        f"give optimizer.{bounds[1] if given == [bounds[0]] else bounds[0]} too",
    )
    if given:
        _require(opt.min_speed_cm_s >= 0, f"optimizer.min_speed_cm_s: {opt.min_speed_cm_s} must be >= 0 cm/s")
        _require(
            opt.max_cost_of_transport > 0,
            f"optimizer.max_cost_of_transport: {opt.max_cost_of_transport} must be > 0",
        )


def _validate_context(cfg: DictConfig) -> None:
    """``optimizer.context=slope``: one GP over (gait, slope), the schedule's slopes within its range, the
    baseline's ``slope`` too; single-objective, on the GP, without a prior, on a simulated land floor."""
    from allibot.backends.config import RobotBackendConfig

    opt = cfg.optimizer
    if opt.context is None:
        return
    with_context = f"with optimizer.context={opt.context}"
    _require(
        list(opt.objectives) == [SPEED],
        f"optimizer.objectives: [{','.join(opt.objectives)}] is not supported {with_context}; allowed: [{SPEED}]",
    )
    _require(opt.prior is None, f"optimizer.prior: models one slope's speed; not {with_context}")
    _require(
        opt.strategy == Strategy.bo,
        f"optimizer.strategy: '{opt.strategy}' has no model to recommend a gait per slope; "
        f"{with_context} allowed: bo (the GP)",
    )
    _require(
        cfg.terrain.water is None,
        f"optimizer.context: {opt.context} on water, whose surface is level; allowed on the land terrains",
    )
    _require(
        OmegaConf.get_type(cfg.backend) is not RobotBackendConfig,
        f"optimizer.context: {opt.context} changes the floor every trial, which a robot cannot; "
        "allowed with backend=mujoco or backend=pybullet",
    )
    bounds = list(opt.context_range)
    _require(
        len(bounds) == 2 and -MAX_SLOPE_DEG <= bounds[0] < bounds[1] <= MAX_SLOPE_DEG,
        f"optimizer.context_range: {bounds} is not allowed; allowed: [low, high] degrees with "
        f"-{MAX_SLOPE_DEG:g} <= low < high <= {MAX_SLOPE_DEG:g}",
    )
    low, high = bounds
    # Without a schedule, the trials visit every whole degree of the range (allibot.optim.context).
    schedule = list(opt.context_schedule) if opt.context_schedule is not None else None
    outside = [s for s in schedule or [] if not low <= s <= high]
    _require(
        (bool(schedule) if schedule is not None else math.ceil(low) <= math.floor(high)) and not outside,
        f"optimizer.context_schedule: {outside[0] if outside else '[]'} is not allowed; allowed: slopes in "
        f"optimizer.context_range [{low:g}, {high:g}]",
    )
    _require(
        low <= cfg.slope <= high,
        f"slope: {cfg.slope:g} (where the baseline runs) is outside optimizer.context_range [{low:g}, {high:g}]; "
        f"allowed: {low:g} to {high:g} degrees",
    )


def _validate_evaluate_from_run(cfg: DictConfig) -> None:
    """``evaluate.from_run``: a finished contextual optimization, asked for a slope in its range."""
    from allibot.record.results import RESULT_FILE

    source = cfg.evaluate.from_run
    if source is None:
        return
    key = "evaluate.from_run"
    _require(cfg.mode == Mode.evaluate, f"{key}: asks a contextual run for its gait; needs mode=evaluate")
    path = Path(str(source)) / RESULT_FILE
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        record = None
    _require(
        isinstance(record, dict) and record.get("mode") == "optimize",
        f"{key}: '{source}' holds no optimization run (no result.json with mode optimize)",
    )
    context = record.get("context")
    _require(
        context is not None,
        f"{key}: '{source}' is not a contextual optimization; allowed: a run with optimizer.context=slope",
    )
    _require(
        record.get("status") == "completed",
        f"{key}: '{source}' has not finished ({record.get('status')}); allowed: a completed run "
        f"(resume it first: python -m allibot resume={source})",
    )
    low, high = context["range"]
    _require(
        low <= cfg.slope <= high,
        f"slope: {cfg.slope:g} is outside the range '{source}' was optimized over; "
        f"allowed: {low:g} to {high:g} degrees",
    )


def _validate_prior(opt: DictConfig) -> None:
    if opt.prior is None:
        return
    prior = opt.prior
    items = [prior] if isinstance(prior, str) else list(prior) if OmegaConf.is_list(prior) else None
    _require(
        bool(items) and all(isinstance(s, str) and s.strip() for s in items),
        f"optimizer.prior: expected a run dir, an MLflow run id, or a list of them; got {opt.prior!r}",
    )
    _require(
        opt.strategy == Strategy.bo, f"optimizer.prior: needs optimizer.strategy=bo (the GP), not '{opt.strategy}'"
    )
    _require(
        0 <= opt.prior_seed_points <= opt.max_evaluations,
        f"optimizer.prior_seed_points: {opt.prior_seed_points} must be a whole number from 0 to "
        f"optimizer.max_evaluations ({opt.max_evaluations})",
    )
    _require(
        opt.transfer != Transfer.mtgp or opt.noise == NoiseModel.fitted,
        "optimizer.transfer: mtgp fits each source's noise level, not optimizer.noise=measured; "
        "allowed with it: prior_mean",
    )


def _validate_task(task: DictConfig) -> None:
    for key in ("goal_distance_m", "acceptance_radius_m", "timeout_s", "control_hz", "arena_half_width_m"):
        _require(task[key] > 0, f"task.{key}: {task[key]} must be > 0")
    _require(
        task.acceptance_radius_m < task.goal_distance_m,
        f"task.acceptance_radius_m: {task.acceptance_radius_m} must be smaller than task.goal_distance_m",
    )


def _validate_robot(robot: DictConfig) -> None:
    for i, link in enumerate(robot.links):
        for key in ("length", "width", "height", "mass"):
            _require(link[key] > 0, f"robot.links.{i}.{key}: {link[key]} must be > 0 ({link.name})")
    for key in ("thigh_length", "shank_length", "thigh_mass", "shank_mass", "foot_radius"):
        _require(robot.leg[key] > 0, f"robot.leg.{key}: {robot.leg[key]} must be > 0")
    for key in ("radius", "mass"):
        _require(robot.wheel[key] > 0, f"robot.wheel.{key}: {robot.wheel[key]} must be > 0")
    for key in ("stall_torque_nm", "max_speed_deg_s", "kp_nm_per_rad", "supply_voltage_v"):
        _require(robot.servo[key] > 0, f"robot.servo.{key}: {robot.servo[key]} must be > 0")
    for key in ("lag_s", "deadband_deg"):
        _require(robot.servo[key] >= 0, f"robot.servo.{key}: {robot.servo[key]} must be >= 0 (0: ideal)")
    servo = robot.servo
    _require(servo.idle_current_a >= 0, f"robot.servo.idle_current_a: {servo.idle_current_a} must be >= 0")
    _require(
        servo.stall_current_a > servo.idle_current_a,
        f"robot.servo.stall_current_a: {servo.stall_current_a} must be above robot.servo.idle_current_a "
        f"({servo.idle_current_a})",
    )
    _require(robot.mass_scale > 0, f"robot.mass_scale: {robot.mass_scale} must be > 0")
    _require(robot.leg.foot_grip > 0, f"robot.leg.foot_grip: {robot.leg.foot_grip} must be > 0")
    _require(
        robot.leg.foot_preload < robot.leg.shank_length,
        f"robot.leg.foot_preload: {robot.leg.foot_preload} must be smaller than robot.leg.shank_length",
    )


def _validate_resume(cfg: DictConfig) -> None:
    if cfg.resume is None:
        return
    _require(cfg.mode == Mode.optimize, f"resume: only an optimization can be resumed, not mode={cfg.mode}")
    _require(
        read_mode(cfg.resume) == "optimize",
        f"resume: '{cfg.resume}' holds no optimization run (no result.json with mode optimize)",
    )


def _validate_tracking(tracking: DictConfig) -> None:
    """A store MLflow can open, and a server's URL without a password: ``tracking.uri`` is written to
    ``config.yaml``, MLflow and the terminal, where MLflow's variables are not. No line says the password."""
    uri = str(tracking.uri)
    scheme = uri.split("://", 1)[0].split("+", 1)[0] if "://" in uri else "file"
    _require(
        scheme not in SERVER_SCHEMES or _password(uri) is None,
        "tracking.uri: a password in the URI would be written to config.yaml and MLflow; "
        "give the URI without it and set MLFLOW_TRACKING_USERNAME and MLFLOW_TRACKING_PASSWORD",
    )
    _require(
        scheme in TRACKING_SCHEMES,
        f"tracking.uri: '{_without_password(uri)}' has the scheme '{scheme}'; "
        f"allowed: {', '.join(TRACKING_SCHEMES)} (or a folder)",
    )
    port = int(tracking.live_port)
    _require(0 <= port <= 65535, f"tracking.live_port: {port} is not a port; allowed: 0 (a free one) to 65535")
    fps, linger = float(tracking.live_camera_fps), float(tracking.live_linger_s)
    _require(
        math.isfinite(fps) and fps >= 0,
        f"tracking.live_camera_fps: {fps:g}; allowed: 0 (no camera picture) or more pictures a second",
    )
    _require(math.isfinite(linger) and linger >= 0, f"tracking.live_linger_s: {linger:g}; allowed: 0 s or more")


def _password(uri: str) -> str | None:
    try:
        return urlsplit(uri).password
    except ValueError:  # not a URL (a malformed host): no password to find in it
        return None


def _without_password(uri: str) -> str:
    """``uri`` as it may be shown: a password in it replaced by ``***``."""
    if (password := _password(uri)) is None:
        return uri
    parts = urlsplit(uri)
    user = parts.username or ""
    return urlunsplit(parts._replace(netloc=parts.netloc.replace(f"{user}:{password}@", f"{user}:***@", 1)))


def warnings_for(cfg: DictConfig) -> list[str]:
    """Allowed but probably not meant: one line each, printed before the run starts."""
    out = []
    water = cfg.terrain.water is not None
    if water and cfg.slope != 0:
        out.append(f"slope: {cfg.slope:g} is ignored on water (the surface is level)")
    if water and cfg.gait.name != "anguilliform":
        out.append(
            f"gait: {cfg.gait.name} on water paddles with the legs; the thesis swims with gait=anguilliform"
        )
    if not water and cfg.gait.name == "anguilliform":
        out.append("gait: anguilliform on land slithers on the passive wheels; the thesis walks with gait=trot")
    if cfg.backend.get("calibration") is not None:
        out.append("backend.calibration: deprecated, read for this release only; the new key is backend.floor_map")
    return out


def _validate_calibrate(cfg: DictConfig) -> None:
    cal = cfg.calibrate
    _require(
        cal.data is not None,
        "calibrate.data: missing; give the measured points: a run dir, a result.json or a CSV",
    )
    _require(len(cal.parameters) > 0, "calibrate.parameters: empty; give at least one key: [low, high]")
    terrains = sorted(p.stem for p in (CONF_DIR / "terrain").glob("*.yaml"))
    for key, bounds in cal.parameters.items():
        base, terrain = split_scope(key)
        _require(
            terrain is None or terrain in terrains,
            f"calibrate.parameters: '{key}' is scoped to terrain '{terrain}'; allowed: {', '.join(terrains)}",
        )
        # A scoped key is a key of that terrain's config (terrain.water.reactive_mass@water on land).
        where = cfg if terrain is None or terrain == cfg.terrain.name else compose_config([f"terrain={terrain}"])
        value = OmegaConf.select(where, base, default=None)
        _require(
            _is_number(value),
            f"calibrate.parameters: '{key}' is not a numeric config key; e.g. robot.leg.foot_grip, "
            "robot.servo.lag_s, terrain.friction@slip, gait.params.A_H, terrain.water.drag_along@water",
        )
        _require(
            len(bounds) == 2 and all(_is_number(b) for b in bounds) and bounds[0] < bounds[1],
            f"calibrate.parameters: '{key}' expects [low, high], numbers with low < high; got {list(bounds)}",
        )
    for key in cal.fit or []:
        _require(
            key in cal.parameters,
            f"calibrate.fit: '{key}' has no range in calibrate.parameters; allowed: {', '.join(cal.parameters)} "
            f"(add one with 'calibrate.parameters={{{key}:[low,high]}}')",
        )
    _require(cal.fit is None or len(cal.fit) > 0, "calibrate.fit: empty; name at least one key, or null for all")
    _require(cal.seed_points >= 1, f"calibrate.seed_points: {cal.seed_points} must be >= 1")
    _require(
        cal.evaluations >= cal.seed_points,
        f"calibrate.evaluations: {cal.evaluations} must be >= calibrate.seed_points ({cal.seed_points})",
    )
    _require(cal.workers >= 0, f"calibrate.workers: {cal.workers} must be >= 0 (0: one per core)")
    _require(cal.hold_out >= 0, f"calibrate.hold_out: {cal.hold_out} must be >= 0 (a count, or a fraction < 1)")
    _require(
        cal.profile_points == 0 or cal.profile_points >= 2,
        f"calibrate.profile_points: {cal.profile_points} must be 0 (no profile) or >= 2 (both bounds)",
    )
    _require(
        cal.determined_tolerance > 0,
        f"calibrate.determined_tolerance: {cal.determined_tolerance} must be > 0 (an msle difference)",
    )


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
