"""OpenCV capture on its own thread: the loop always gets the newest frame, and knows its age.

``source`` is a device index (``0``), a video file, or a stream URL (the emulator's MJPEG
stream). ``latest()`` returns the newest frame with the time it was read on ``clock``
(the wall clock, or the emulator's simulated time); a camera that stopped delivering is
noticed by that age, not by a hang.
"""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np

from allibot.core.clock import WallClock
from allibot.core.errors import BackendFault


class CameraError(BackendFault):
    """The camera cannot be opened, or stopped delivering frames."""


class Camera:
    def __init__(self, source: int | str, open_timeout_s: float = 10.0, clock: WallClock | None = None) -> None:
        self.clock = clock or WallClock()
        self.source = int(source) if isinstance(source, str) and source.isdigit() else source
        self._capture = cv2.VideoCapture(self.source)
        if not self._capture.isOpened():
            raise CameraError(f"backend.camera: cannot open '{source}'")
        self._frame: np.ndarray | None = None
        self._stamp = 0.0
        self.frames = 0
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="allibot-camera", daemon=True)
        self._thread.start()
        if not self._ready.wait(open_timeout_s):
            self.close()
            raise CameraError(f"backend.camera: no frame from '{source}' within {open_timeout_s:g} s")

    def _run(self) -> None:
        while not self._stop.is_set():
            ok, frame = self._capture.read()
            if not ok:
                time.sleep(0.01)
                continue
            self._frame, self._stamp = frame, self.clock.now()
            self.frames += 1
            self._ready.set()

    def latest(self, max_age_s: float = 0.5) -> tuple[np.ndarray, float]:
        """The newest frame and its timestamp; ``CameraError`` when it is older than ``max_age_s``."""
        frame, stamp = self._frame, self._stamp
        if frame is None or self.clock.now() - stamp > max_age_s:
            raise CameraError(f"camera stalled: no new frame for {self.clock.now() - stamp:.1f} s")
        return frame, stamp

    def wait_newer(self, than: float, timeout_s: float) -> None:
        """Block until a frame newer than ``than`` arrived (or the timeout passed)."""
        self.clock.wait_until(lambda: self._stamp > than, timeout_s, at=than)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._capture.release()
