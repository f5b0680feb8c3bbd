"""An MJPEG stream over HTTP (``multipart/x-mixed-replace``), read part by part.

OpenCV's capture hides each part's headers. This reader keeps them: a part that names
its frame's time in ``X-Allibot-Time`` (µs of simulated time, as the emulator's camera
does) gives that time, so the frame is stamped on the clock it was drawn on, not when
it happened to arrive.
"""

from __future__ import annotations

import urllib.request

import cv2
import numpy as np

TIME_HEADER = "x-allibot-time"


class NotMjpeg(OSError):
    """The URL answers, but not with an MJPEG stream: another reader should try it."""


class MjpegStream:
    """``read()`` returns the next frame and its stamp in seconds (None when the part names
    none); it raises ``OSError`` when the stream ends or times out (``timeout_s``)."""

    def __init__(self, url: str, timeout_s: float) -> None:
        self._reply = urllib.request.urlopen(url, timeout=timeout_s)
        if self._reply.headers.get_content_type() != "multipart/x-mixed-replace":
            self._reply.close()
            raise NotMjpeg(f"{url} is not an MJPEG stream")

    def read(self) -> tuple[np.ndarray, float | None]:
        while True:
            headers = self._part_headers()
            body = self._reply.read(int(headers.get("content-length", "0")))
            frame = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_COLOR)
            if frame is not None:
                stamp = headers.get(TIME_HEADER)
                return frame, None if stamp is None else int(stamp) / 1e6

    def _part_headers(self) -> dict[str, str]:
        """The next part's headers, the boundary line and blank lines before them skipped."""
        headers: dict[str, str] = {}
        while True:
            line = self._reply.readline()
            if not line:
                raise ConnectionResetError("the MJPEG stream ended")
            text = line.decode("latin-1").strip()
            if not text:
                if headers:
                    return headers
                continue
            name, colon, value = text.partition(":")
            if colon:
                headers[name.strip().lower()] = value.strip()

    def close(self) -> None:
        self._reply.close()
