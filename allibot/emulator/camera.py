"""The emulator's overhead camera: a pinhole camera 2.5 m above the course, drawn from the
simulation when the emulator says (``draw``) and served as an MJPEG stream on 127.0.0.1,
with optional pixel noise; and the HTTP hooks for tests (``/fault``, ``/truth``).

Each part of the stream names its frame's simulated time in an ``X-Allibot-Time``
header (µs), which a host on the emulator's clock takes as the frame's timestamp.
"""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler
from typing import TYPE_CHECKING
from urllib.parse import parse_qs, urlparse

import cv2
import numpy as np

from allibot.vision.floor_map import FloorMap

if TYPE_CHECKING:
    from allibot.emulator.robot import EmulatedRobot

WIDTH, HEIGHT = 640, 480
TIME_HEADER = "X-Allibot-Time"
NOISE_FIELDS = 8  # pixel noise drawn once, one field after another: drawing it per frame cost more than the rest


class PinholeCamera:
    """Looking straight down from ``height`` above (cx, cy); image x along the course."""

    def __init__(self, center_xy=(0.5, 0.0), height=2.5, focal_px=900.0) -> None:
        self.center, self.height, self.f = np.asarray(center_xy, float), height, focal_px

    def project(self, xyz: np.ndarray) -> np.ndarray:
        xyz = np.atleast_2d(xyz)
        depth = self.height - xyz[:, 2]
        u = WIDTH / 2 + self.f * (xyz[:, 0] - self.center[0]) / depth
        v = HEIGHT / 2 - self.f * (xyz[:, 1] - self.center[1]) / depth
        return np.stack([u, v], axis=1)

    def floor_map(self, plane_z: float) -> FloorMap:
        floor = np.array([[0, -0.4], [1.2, -0.4], [1.2, 0.4], [0, 0.4]], float)
        pixels = self.project(np.column_stack([floor, np.full(4, plane_z)]))
        return FloorMap.from_points(pixels, floor)


class CameraServer:
    """The overhead camera as an MJPEG stream, plus the test hooks /fault and /truth."""

    def __init__(self, robot: EmulatedRobot, noise: float) -> None:
        self.robot, self.noise = robot, noise
        self.camera = PinholeCamera()
        marker_z = robot.geometry.link_height + robot.geometry.links[1].half_size[2]
        self.floor_map = self.camera.floor_map(marker_z)
        self.marker_z = marker_z
        self._jpeg, self._stamp_us, self._frames = b"", 0, 0
        self._new_frame = threading.Condition()
        self._floor = np.empty((HEIGHT, WIDTH, 3), np.uint8)
        self._floor[:] = (120, 128, 135)  # once: np.full with a colour costs more than the rest of a frame
        rng, fields = np.random.default_rng(0), NOISE_FIELDS if noise else 0
        # Each field as the pixels it raises and the pixels it lowers, added with saturation.
        self._noise: list[tuple[np.ndarray, np.ndarray]] = []
        for _ in range(fields):
            field = np.rint(rng.normal(0, noise, (HEIGHT, WIDTH, 3)))
            self._noise.append((np.clip(field, 0, 255).astype(np.uint8), np.clip(-field, 0, 255).astype(np.uint8)))

    def render(self) -> np.ndarray:
        img = self._floor.copy()
        goal = self.camera.project(np.array([*self.robot.goal, 0.0]))[0]
        cv2.circle(
            img, tuple(int(v) for v in goal), int(self.robot.radius * self.camera.f / 2.5), (200, 200, 200), 1
        )
        obs = self.robot.obs
        heading = np.arctan2(*(obs.red_xy - obs.green_xy)[::-1])
        center = np.array([*(0.5 * (obs.red_xy + obs.green_xy)), self.marker_z])
        c, s = np.cos(heading), np.sin(heading)
        corners = np.array([[0.33, 0.055], [0.33, -0.055], [-0.30, -0.055], [-0.30, 0.055]])
        body = np.column_stack(
            [
                center[0] + corners[:, 0] * c - corners[:, 1] * s,
                center[1] + corners[:, 0] * s + corners[:, 1] * c,
                np.full(4, self.marker_z),
            ]
        )
        cv2.fillPoly(img, [self.camera.project(body).astype(np.int32)], (60, 60, 60))
        markers = [(obs.green_xy, (40, 200, 40))]
        if not self.robot.faults.active("occlude"):
            markers.append((obs.red_xy, (30, 30, 220)))
        for xy, color in markers:
            px = self.camera.project(np.array([*xy, self.marker_z]))[0]
            cv2.circle(img, (int(round(px[0])), int(round(px[1]))), 7, color, -1, lineType=cv2.LINE_AA)
        if self.noise:
            up, down = self._noise[self._frames % NOISE_FIELDS]
            img = cv2.subtract(cv2.add(img, up), down)
        return img

    def draw(self, sim_us: int) -> None:
        """The frame of simulated time ``sim_us``, drawn now and streamed next."""
        ok, jpeg = cv2.imencode(".jpg", self.render(), [cv2.IMWRITE_JPEG_QUALITY, 85])
        self._frames += 1
        if ok:
            with self._new_frame:
                self._jpeg, self._stamp_us = jpeg.tobytes(), sim_us
                self._new_frame.notify_all()

    def handler(self):
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args) -> None:  # quiet
                pass

            def do_GET(self) -> None:  # noqa: N802 - http.server's name
                url = urlparse(self.path)
                if url.path == "/stream.mjpg":
                    self.send_response(200)
                    self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                    self.end_headers()
                    last = b""
                    try:
                        while True:
                            with server._new_frame:  # the newest frame, as soon as it is drawn
                                if server._jpeg is last:
                                    server._new_frame.wait(timeout=1.0)
                                jpeg, stamp_us = server._jpeg, server._stamp_us
                            if jpeg and jpeg is not last:
                                self.wfile.write(
                                    f"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n"
                                    f"{TIME_HEADER}: {stamp_us}\r\n\r\n".encode()
                                    + jpeg
                                    + b"\r\n"
                                )
                                self.wfile.flush()
                                last = jpeg
                    except (BrokenPipeError, ConnectionResetError):
                        return
                reply, code = {}, 200
                if url.path == "/fault":
                    q = parse_qs(url.query)
                    after = q.get("after_start")
                    server.robot.faults.set(
                        q["kind"][0], float(q.get("seconds", ["2"])[0]), float(after[0]) if after else None
                    )
                    reply = {"ok": True}
                elif url.path == "/truth":
                    with server.robot.lock:
                        reply = {
                            "runs": server.robot.truth,
                            "state": server.robot.firmware.state.name,
                            "estops": server.robot.estops,
                        }
                else:
                    code = 404
                body = json.dumps(reply).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

        return Handler
