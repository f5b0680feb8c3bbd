"""What the live page's camera shows (``allibot.tracking.live_camera``): the overhead camera's newest
frame on the robot, the simulated robot from the videos' follow camera in simulation.

A picture only reads the engine's state, as a video's frame does: a run's results are those it has
without them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from allibot.backends.base import Backend
from allibot.backends.config import MujocoBackendConfig, PybulletBackendConfig, RobotBackendConfig
from allibot.core.interfaces import Observation
from allibot.render.recording import CAMERA_HEIGHT_M
from allibot.render.renderer import Renderer, renderer_for
from allibot.render.scene import CameraPose, FollowCamera, Scene
from allibot.tracking.live_camera import PictureSource

# Pixels (width, height) of a rendered picture: TinyRenderer's cost goes with its pixels.
LIVE_SIZES = {MujocoBackendConfig: (480, 360), PybulletBackendConfig: (320, 240)}


class CameraPictures:
    """The robot's overhead camera: its newest frame, whatever its age (a stalled camera shows its last)."""

    def __init__(self, backend: Backend) -> None:
        self.camera = backend.camera  # a RobotBackend's

    def snapshot(self, obs: Observation) -> np.ndarray | None:
        from allibot.vision.camera import CameraError

        try:
            frame, _ = self.camera.latest(max_age_s=float("inf"))
        except CameraError:  # no frame yet
            return None
        return frame

    def open(self) -> None:
        """The camera is the backend's: it opened it."""

    def picture(self, snapshot: np.ndarray) -> np.ndarray:
        return snapshot

    def close(self) -> None:
        """The camera is the backend's: it closes it."""


class Following:
    """The follow camera's pose at each snapshot's simulated time, starting over with each run."""

    def __init__(self, scene: Scene) -> None:
        self.height_m = scene.floor_height + CAMERA_HEIGHT_M
        self.camera = FollowCamera(self.height_m)
        self._last_time: float | None = None

    def pose(self, obs: Observation) -> CameraPose | None:
        if not obs.finite or obs.red_xy is None or obs.green_xy is None:
            return None
        if self._last_time is None or obs.time < self._last_time:  # the next run
            self.camera, self._last_time = FollowCamera(self.height_m), obs.time
        pose = self.camera.follow(0.5 * (obs.red_xy + obs.green_xy), obs.time - self._last_time)
        self._last_time = obs.time
        return pose


class MujocoPictures:
    """MuJoCo's state copied at the tick (``mj_copyData``, microseconds) and drawn on the camera's
    thread, which holds the renderer and its GL context; one copy, as no snapshot is taken while one
    is drawn."""

    def __init__(self, backend: Backend, scene: Scene) -> None:
        import mujoco

        self.backend, self.scene, self.following = backend, scene, Following(scene)
        self._copy = mujoco.MjData(backend.model)
        self._renderer: Renderer | None = None

    def open(self) -> None:
        from allibot.render.mujoco_renderer import MujocoRenderer

        size = LIVE_SIZES[MujocoBackendConfig]
        self._renderer = MujocoRenderer(self.backend, self.scene, *size, data=self._copy)

    def snapshot(self, obs: Observation) -> tuple[Any, CameraPose] | None:
        import mujoco

        pose = self.following.pose(obs)
        if pose is None:
            return None
        mujoco.mj_copyData(self._copy, self.backend.model, self.backend.data)
        return self._copy, pose

    def picture(self, snapshot: tuple[Any, CameraPose]) -> np.ndarray:
        _, pose = snapshot
        return self._renderer.frame(pose)[:, :, ::-1]

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()


class PybulletPictures:
    """PyBullet's state lives in its client: the picture is drawn at the tick, on the engine's thread
    (its visual-only props added to the engine's world at the first)."""

    def __init__(self, backend: Backend, scene: Scene) -> None:
        self.backend, self.scene, self.following = backend, scene, Following(scene)
        self._renderer: Renderer | None = None

    def snapshot(self, obs: Observation) -> np.ndarray | None:
        pose = self.following.pose(obs)
        if pose is None:
            return None
        if self._renderer is None:
            self._renderer = renderer_for(self.backend, self.scene, LIVE_SIZES[PybulletBackendConfig])
        return self._renderer.frame(pose)[:, :, ::-1]

    def open(self) -> None:
        """Nothing yet: the props go into the engine's world on its own thread, at the first snapshot."""

    def picture(self, snapshot: np.ndarray) -> np.ndarray:
        return snapshot

    def close(self) -> None:
        """The props go with the engine's client."""


def pictures_of(backend: Backend, scene: Scene) -> PictureSource | None:
    """The robot's camera or a simulator's pictures of ``scene``; None for a backend with neither."""
    if isinstance(backend.config, RobotBackendConfig):
        return CameraPictures(backend)
    if isinstance(backend.config, MujocoBackendConfig):
        return MujocoPictures(backend, scene)
    if isinstance(backend.config, PybulletBackendConfig):
        return PybulletPictures(backend, scene)
    return None
