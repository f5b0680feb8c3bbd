"""The typed configs a backend is built from: its own settings (``conf/backend``) and the world (``conf/terrain``).

One dataclass per backend, as LeRobot gives each device its config class, and the one
home of every default: the YAML files only name what differs. They are defined here,
beside the backends that read them and free of any engine import, and registered in
Hydra's ConfigStore by ``allibot.config.schema``, so ``backend.timestep=...`` is
type-checked while composing.
"""

from __future__ import annotations

from dataclasses import dataclass

from omegaconf import MISSING

from allibot.physics.water import WaterConfig


@dataclass
class TerrainConfig:
    name: str = MISSING
    friction: float = MISSING  # sliding friction coefficient of the ground against rubber feet
    description: str = ""
    water: WaterConfig | None = None  # set: no ground; the robot floats and swims


@dataclass
class BackendConfig:
    name: str = MISSING  # what result.json and the logs call the backend


@dataclass
class SimulatorConfig(BackendConfig):
    """What every simulation engine is given."""

    timestep: float = 0.002  # s, one physics step
    solver_iterations: int = MISSING  # each engine's own (its config class sets it)
    start_jitter_m: float = 0.01  # seeded start-pose noise, so repeats differ as on the robot
    start_jitter_deg: float = 2.0


@dataclass
class MujocoBackendConfig(SimulatorConfig):
    name: str = "mujoco"
    solver_iterations: int = 20


@dataclass
class PybulletBackendConfig(SimulatorConfig):
    name: str = "pybullet"
    solver_iterations: int = 50
    position_gain: float = 0.3  # Bullet's motor-constraint gain for the position servos


@dataclass
class RobotBackendConfig(BackendConfig):
    name: str = "robot"
    port: str = "/dev/ttyUSB0"  # the ZigBee serial adapter (or the emulator's pty, or socket://host:port)
    baudrate: int = 57600
    camera: str = "0"  # device index, video file or stream URL
    floor_map: str = "floor_map.json"  # the camera's pixel → floor homography, from python -m allibot.floormap
    calibration: str | None = None  # floor_map's old name, read for one release (a warning names the new key)
    interactive: bool = True  # prompt the operator between runs; false for automation
    max_frame_age_s: float = 0.5  # s; a newest frame older than this: the camera stalled
    marker_lost_s: float = 1.0  # s a marker may stay unseen (its last position held) before the run fails
    status_timeout_s: float = 1.5  # s without STATUS from the robot: the link is down
    clock: str = ""  # the emulator's clock file: run on its simulated time (lock-step); empty: the wall clock

    def __post_init__(self) -> None:
        if self.calibration is not None:
            self.floor_map = self.calibration
