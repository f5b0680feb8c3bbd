"""The camera on its own thread: the loop always gets the newest frame, and knows its age.

``source`` is a device index (``0``), a video file, or a stream URL: an HTTP MJPEG stream
(the emulator's) is read by ``mjpeg.py``, anything else by OpenCV. ``latest()`` returns the
newest frame with its timestamp on ``clock``: when it was read on the wall clock, or, on
the emulator's clock, the simulated time the stream names for it. A camera that stopped
delivering is noticed by that age, not by a hang.
"""

from __future__ import annotations

import contextlib
import threading
import time

import cv2
import numpy as np

from allibot.core.clock import WallClock
from allibot.core.errors import BackendFault
from allibot.vision.mjpeg import MjpegStream, NotMjpeg

READ_TIMEOUT_S = 5.0  # wall s an HTTP stream may stay silent before it is opened again


class CameraError(BackendFault):
    """The camera cannot be opened, or stopped delivering frames."""


class Camera:
    def __init__(self, source: int | str, open_timeout_s: float = 10.0, clock: WallClock | None = None) -> None:
        self.clock = clock or WallClock()
        self.source = int(source) if isinstance(source, str) and source.isdigit() else source
        self._capture: cv2.VideoCapture | None = None
        self._stream = self._open_stream()
        if self._stream is None:
            self._capture = cv2.VideoCapture(self.source)
            if not self._capture.isOpened():
                raise CameraError(f"backend.camera: cannot open '{source}'")
        self._newest: tuple[np.ndarray | None, float] = (None, 0.0)
        self.frames = 0
        self._ready = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="allibot-camera", daemon=True)
        self._thread.start()
        if not self._ready.wait(open_timeout_s):
            self.close()
            raise CameraError(f"backend.camera: no frame from '{source}' within {open_timeout_s:g} s")

    def _open_stream(self) -> MjpegStream | None:
        """An HTTP MJPEG stream, read by ``MjpegStream``; None for any other source."""
        if not (isinstance(self.source, str) and self.source.startswith(("http://", "https://"))):
            return None
        try:
            return MjpegStream(self.source, READ_TIMEOUT_S)
        except NotMjpeg:
            return None
        except OSError as exc:
            raise CameraError(f"backend.camera: cannot open '{self.source}' ({exc})") from None

    def _read(self) -> tuple[np.ndarray, float | None] | None:
        """The next frame and the time its stream names, if any; None when there is none yet."""
        if self._capture is not None:
            ok, frame = self._capture.read()
            return (frame, None) if ok else None
        try:
            assert self._stream is not None
            return self._stream.read()
        except OSError:  # the stream ended or went silent: open it again, unless closing
            if not self._stop.is_set():
                with contextlib.suppress(CameraError):
                    self._stream = self._open_stream()
            return None

    @property
    def _stamp(self) -> float:
        return self._newest[1]

    def _run(self) -> None:
        while not self._stop.is_set():
            read = self._read()
            if read is None:
                time.sleep(0.01)
                continue
            frame, named = read
            stamp = self.clock.stamp(named)
            self._newest = (frame, stamp)
            self.frames += 1
            self.clock.frame_arrived(stamp)
            self._ready.set()

    def latest(self, max_age_s: float = 0.5) -> tuple[np.ndarray, float]:
        """The newest frame and its timestamp; ``CameraError`` when it is older than ``max_age_s``."""
        frame, stamp = self._newest
        if frame is None or self.clock.now() - stamp > max_age_s:
            raise CameraError(f"camera stalled: no new frame for {self.clock.now() - stamp:.1f} s")
        return frame, stamp

    def wait_newer(self, than: float, timeout_s: float) -> None:
        """Block until a frame newer than ``than`` arrived (or the timeout passed)."""
        self.clock.wait_until(lambda: self._stamp > than, timeout_s, at=than)

    def close(self) -> None:
        self._stop.set()
        if self._stream is not None:
            self._stream.interrupt()  # the thread's read ends now, then the stream is closed
        self._thread.join(timeout=2.0)
        if self._stream is not None:
            with contextlib.suppress(OSError):
                self._stream.close()
        if self._capture is not None:
            self._capture.release()
