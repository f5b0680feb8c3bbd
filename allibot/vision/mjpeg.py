"""An MJPEG stream over HTTP (``multipart/x-mixed-replace``), read part by part.

OpenCV's capture hides each part's headers. This reader keeps them: a part that names
its frame's time in ``X-Allibot-Time`` (µs of simulated time, as the emulator's camera
does) gives that time, so the frame is stamped on the clock it was drawn on, not when
it happened to arrive.
"""

from __future__ import annotations

import contextlib
import http.client
import socket
from urllib.parse import urlsplit

import cv2
import numpy as np

TIME_HEADER = "x-allibot-time"


class NotMjpeg(OSError):
    """The URL answers, but not with an MJPEG stream: another reader should try it."""


class MjpegStream:
    """``read()`` returns the next frame and its stamp in seconds (None when the part names
    none); it raises ``OSError`` when the stream ends or times out (``timeout_s``), or once
    ``interrupt()`` was called."""

    def __init__(self, url: str, timeout_s: float) -> None:
        parts = urlsplit(url)
        kind = http.client.HTTPSConnection if parts.scheme == "https" else http.client.HTTPConnection
        connection = kind(parts.netloc, timeout=timeout_s)
        connection.connect()
        # Kept for interrupt(): the connection lets go of it once the reply says it closes.
        self._socket: socket.socket = connection.sock
        connection.request("GET", parts.path + (f"?{parts.query}" if parts.query else ""))
        self._reply = connection.getresponse()
        if self._reply.status != 200 or self._reply.headers.get_content_type() != "multipart/x-mixed-replace":
            self.close()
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

    def interrupt(self) -> None:
        """A read blocked on another thread ends now, with ``OSError``; so does every later read.
        A stream that sends nothing more (an emulator stopped for this host) would otherwise
        hold that read, and ``close()``, until its timeout."""
        with contextlib.suppress(OSError):  # already shut
            self._socket.shutdown(socket.SHUT_RDWR)

    def close(self) -> None:
        """Closes the stream; ``interrupt()`` it first while another thread may be reading it."""
        self.interrupt()
        self._reply.close()
        self._socket.close()
