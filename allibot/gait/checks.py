"""What a gait accepts: its own parameter names, a positive period, its angles within the robot's joints.

Each pattern class declares ``param_names`` and ``angles``; these checks read them, so a new
gait brings its own rules. A failure is one line naming the ``gait.`` key and what is allowed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from allibot.core.errors import ConfigError
from allibot.gait.base import PERIOD, Gait


def pattern_class(target: str) -> type[Gait]:
    """The gait class a ``gait.pattern._target_`` names."""
    from hydra.utils import get_class

    return get_class(target)


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def check_gait(
    name: str,
    pattern: type[Gait],
    params: Mapping[str, float],
    search_space: Mapping[str, Sequence[float]],
    joint_limits: Mapping[str, float],
) -> None:
    """Raise ``ConfigError`` on the first of ``params`` (the baseline) or ``search_space`` (name ->
    [low, high]) that ``pattern`` cannot run; ``joint_limits``: degrees per joint of ``Gait.angles``."""
    allowed = ", ".join(pattern.param_names)
    missing = [n for n in pattern.param_names if n not in params]
    _require(not missing, f"gait.params: {name} needs {', '.join(missing)}")
    unknown = [n for n in params if n not in pattern.param_names]
    _require(
        not unknown, f"gait.params.{unknown[0] if unknown else ''}: not a {name} parameter; allowed: {allowed}"
    )
    if PERIOD in params:
        period = params[PERIOD]
        _require(period > 0, f"gait.params.{PERIOD}: {period} must be a positive period in seconds")
    for angle in pattern.angles:
        _require(params[angle] >= 0, f"gait.params.{angle}: {params[angle]} must be >= 0 degrees")
    limits = {angle: joint_limits[joint] for angle, joint in pattern.angles.items() if joint is not None}
    for angle, limit in limits.items():
        _require(
            params[angle] <= limit,
            f"gait.params.{angle}: {params[angle]} exceeds the robot's collision-free "
            f"limit; allowed: 0 to {limit:g} degrees",
        )
    _require(len(search_space) > 0, "gait.search_space: empty; give at least one name: [low, high]")
    for key, bounds in search_space.items():
        _require(
            key in pattern.param_names, f"gait.search_space.{key}: not a {name} parameter; allowed: {allowed}"
        )
        _require(len(bounds) == 2, f"gait.search_space.{key}: expected [low, high], got {list(bounds)}")
        low, high = bounds
        _require(
            low < high,
            f"gait.search_space.{key}: bounds [{low}, {high}] are inverted or empty; need low < high",
        )
        if key == PERIOD:
            _require(low > 0, f"gait.search_space.{PERIOD}: period bounds must be > 0, got [{low}, {high}]")
        if key in limits:
            _require(
                low >= 0 and high <= limits[key],
                f"gait.search_space.{key}: [{low}, {high}] leaves the robot's range 0 to {limits[key]:g} deg",
            )
