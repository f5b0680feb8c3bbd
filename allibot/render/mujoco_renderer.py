"""MuJoCo's pictures: its own renderer, offscreen (``allibot.render.gl``), of the backend's model and data.

It reads the state and writes only its own scene: the props (``allibot.render.scene``) are added to
that scene each frame, so the model the runs are measured in is the one they were measured in.
"""

from __future__ import annotations

import mujoco
import numpy as np

from allibot.backends.mujoco_backend import MujocoBackend
from allibot.render.gl import offscreen_context
from allibot.render.scene import CameraPose, Scene, Shape

MAX_GEOMS = 2000
HEADLIGHT_AMBIENT, HEADLIGHT_DIFFUSE = (0.45, 0.45, 0.45), (0.6, 0.6, 0.6)


class MujocoRenderer:
    """``frame(pose)``: the backend's current state from ``pose``, an (height, width, 3) uint8 picture.

    **Arguments**: ``backend`` a ``MujocoBackend`` (its ``model`` and ``data`` are read, never
    written), ``scene`` the course, ``width`` and ``height`` in pixels; ``data`` a copy of the
    backend's state to draw instead of its own (``data`` may be replaced between frames). The GL
    context is current on the thread that made the renderer: it draws there. ``close()`` frees it."""

    def __init__(
        self, backend: MujocoBackend, scene: Scene, width: int, height: int, data: mujoco.MjData | None = None
    ) -> None:
        self.model, self.width, self.height = backend.model, width, height
        self.data = backend.data if data is None else data
        # Visual settings of the model, which physics never reads: the offscreen buffer's size, no
        # multisampling (on a CPU's llvmpipe it costs four times the rest of a frame), a brighter headlight.
        visual = self.model.vis
        visual.global_.offwidth = max(visual.global_.offwidth, width)
        visual.global_.offheight = max(visual.global_.offheight, height)
        visual.quality.offsamples = 0
        visual.headlight.ambient[:] = HEADLIGHT_AMBIENT
        visual.headlight.diffuse[:] = HEADLIGHT_DIFFUSE
        self._gl = offscreen_context(width, height)
        self._context = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(self.model, maxgeom=MAX_GEOMS)
        self._option = mujoco.MjvOption()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._viewport = mujoco.MjrRect(0, 0, width, height)
        self._pixels = np.empty((height, width, 3), dtype=np.uint8)
        self._props = [
            (
                mujoco.mjtGeom.mjGEOM_BOX if p.shape == Shape.BOX else mujoco.mjtGeom.mjGEOM_CYLINDER,
                np.array(p.size if p.shape == Shape.BOX else (p.size[0], p.size[2], 0.0)),
                np.array(p.pos),
                np.array(p.rgba, dtype=np.float32),
            )
            for p in scene.props()
        ]

    def frame(self, pose: CameraPose) -> np.ndarray:
        camera = self._camera
        camera.lookat[:] = pose.target
        camera.distance, camera.azimuth, camera.elevation = pose.distance_m, pose.azimuth_deg, pose.elevation_deg
        mujoco.mjv_updateScene(
            self.model, self.data, self._option, None, camera, mujoco.mjtCatBit.mjCAT_ALL, self._scene
        )
        scene, identity = self._scene, np.eye(3).ravel()
        for geom_type, size, pos, rgba in self._props:
            if scene.ngeom >= scene.maxgeom:
                break
            mujoco.mjv_initGeom(scene.geoms[scene.ngeom], geom_type, size, pos, identity, rgba)
            scene.ngeom += 1
        mujoco.mjr_render(self._viewport, scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._viewport, self._context)
        return np.flipud(self._pixels).copy()  # OpenGL's rows run bottom to top

    def close(self) -> None:
        self._context.free()
        self._gl.free()
