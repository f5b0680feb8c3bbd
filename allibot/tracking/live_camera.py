"""The live page's camera: pictures of a ``PictureSource`` (``allibot.render.live_pictures``: the robot's
overhead camera, or the simulated robot rendered), kept as JPEG.

On a tick of the engine the page follows, when a picture is due, the source takes a snapshot of what
it shows (a copy of the engine's state, the camera's newest frame); the camera's own thread draws it
and encodes it, so the engine's thread waits for neither. A picture is due at most ``fps`` times a
second of the wall clock, and only while the wall time spent on snapshots and pictures is under
``SHARE`` of the wall time since the first: a run pays at most about that share of its speed,
whatever the machine's load (a slower renderer gives fewer pictures, never a slower run).
"""

from __future__ import annotations

import threading
import time
from typing import Any, Protocol

import numpy as np

from allibot.core.errors import describe
from allibot.core.interfaces import Observation

SHARE = 0.03  # of the wall time, at most, spent taking pictures
JPEG_QUALITY = 80


class PictureSource(Protocol):
    """What the page's camera shows. ``snapshot(obs)``, on the engine's tick, is what a picture of the
    present state is drawn from (None: nothing to show now); ``picture(snapshot)``, on the camera's
    thread, draws it as an (height, width, 3) uint8 BGR array; no snapshot is taken while one is being
    drawn, so a source may reuse one buffer. ``open()`` and ``close()`` run on the camera's thread
    too, before the first picture and after the last: what ``open`` sets up (a GL context) is paid
    once a run, and not counted in the share."""

    def open(self) -> None: ...

    def snapshot(self, obs: Observation) -> Any | None: ...

    def picture(self, snapshot: Any) -> np.ndarray: ...

    def close(self) -> None: ...


class LiveCamera:
    """``tick(obs)`` takes a snapshot when a picture is due (see the module); ``jpeg()`` is the newest
    picture (None: none yet), ``frames`` how many were made. ``fps``: at most that many a second of the
    wall clock (``tracking.live_camera_fps``). A source that fails stops the pictures, never the run:
    ``failure`` says why. ``close()`` ends its thread; the last picture stays."""

    def __init__(self, source: PictureSource, fps: float) -> None:
        self.source, self.interval_s = source, 1.0 / fps
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._pending: Any | None = None
        self._busy = False  # a snapshot waits or is being drawn
        self._open = True
        self._jpeg: bytes | None = None
        self._frames = 0
        self._started: float | None = None
        self._last = -float("inf")
        self._spent = 0.0
        self.failure: str | None = None  # why there are no more pictures
        self._thread = threading.Thread(target=self._draw, name="live-camera", daemon=True)
        self._thread.start()

    def tick(self, obs: Observation) -> None:
        now = time.perf_counter()
        if self._started is None:
            self._started = now
        if (
            self.failure is not None
            or self._busy
            or now - self._last < self.interval_s
            or self._spent > SHARE * (now - self._started)
        ):
            return
        self._last = now
        try:
            snapshot = self.source.snapshot(obs)
        except Exception as exc:  # as on the camera's thread: the run goes on without pictures
            self.failure = describe(exc)
            return
        with self._lock:
            self._spent += time.perf_counter() - now
            if snapshot is not None:
                self._pending, self._busy = snapshot, True
                self._wake.notify()

    def _draw(self) -> None:
        try:
            self.source.open()
            try:
                self._draw_pictures()
            finally:
                self.source.close()
        except Exception as exc:  # no picture is worth a run: the page says why there is none
            self.failure = describe(exc)

    def _draw_pictures(self) -> None:
        import cv2

        while True:
            with self._lock:
                self._wake.wait_for(lambda: self._pending is not None or not self._open)
                if not self._open:
                    return
                snapshot, self._pending = self._pending, None
            began = time.perf_counter()
            picture = np.ascontiguousarray(self.source.picture(snapshot))
            ok, encoded = cv2.imencode(".jpg", picture, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            with self._lock:
                self._spent += time.perf_counter() - began
                self._busy = False
                if ok:
                    self._jpeg, self._frames = encoded.tobytes(), self._frames + 1

    @property
    def frames(self) -> int:
        return self._frames

    def jpeg(self) -> bytes | None:
        with self._lock:
            return self._jpeg

    def close(self) -> None:
        with self._lock:
            self._open = False
            self._wake.notify()
        self._thread.join()
