"""``python -m allibot.emulator``: a simulated Alli-bot behind a pseudo-terminal, and its overhead camera.

The robot side does what the firmware does (firmware/allibot/allibot.ino): it speaks the
protocol, runs the gait on board from the error angles it receives (the Python gaits,
which the parity test holds equal to the firmware's), enforces the joint limits and
stops in the safe pose when its watchdog fires. Its body is the MuJoCo simulation, run
in real time. The camera is a pinhole camera 2.5 m above the course, drawn from the
simulation and served as an MJPEG stream on 127.0.0.1, with optional noise; its
calibration (the homography of the markers' plane) is written to a file.

When ready it prints ``serial: <path>``, ``camera: <url>`` and ``calibration: <file>``.
Faults for tests: ``GET /fault?kind=occlude|stall|silence|corrupt|drop&seconds=S`` (red
marker hidden, camera frozen, nothing reaches the robot, the robot's frames corrupted,
the radio link gone both ways).
Ground truth: ``GET /truth`` (the runs' true speeds, computed like the host's).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import threading
import time
import tty
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import cv2
import numpy as np

from allibot.backends import ControlCommand
from allibot.config import compose_config
from allibot.config.preflight import preflight
from allibot.control.guidance import PDSteering
from allibot.errors import ConfigError, exit_with
from allibot.experiment import Experiment
from allibot.gait import SteeringOffsets
from allibot.gait.anguilliform import AnguilliformGait
from allibot.gait.trot import TrotGait
from allibot.hardware.protocol import (
    STEERING_FIELDS,
    VERSION,
    Decoder,
    Gait,
    Message,
    Nack,
    State,
    Type,
    gait_params,
)
from allibot.vision.calibration import FloorCalibration

CONTROL_DT = 0.02
FIRMWARE_VERSION = 2  # allibot.ino's kFirmwareVersion
STATUS_DT = 0.1
WIDTH, HEIGHT = 640, 480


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

    def calibration(self, plane_z: float) -> FloorCalibration:
        floor = np.array([[0, -0.4], [1.2, -0.4], [1.2, 0.4], [0, 0.4]], float)
        pixels = self.project(np.column_stack([floor, np.full(4, plane_z)]))
        return FloorCalibration.from_points(pixels, floor)


class Faults:
    def __init__(self) -> None:
        self.until: dict[str, float] = {}

    def set(self, kind: str, seconds: float) -> None:
        self.until[kind] = time.monotonic() + seconds

    def active(self, kind: str) -> bool:
        return time.monotonic() < self.until.get(kind, 0.0)


class EmulatedRobot:
    """Firmware logic around a MuJoCo body, in real time."""

    def __init__(self, overrides: list[str], watchdog_s: float, goal_m: float, radius_m: float) -> None:
        cfg = compose_config(["mode=evaluate", *overrides])
        self.experiment = Experiment(cfg)
        self.backend = self.experiment.backend
        self.geometry = self.experiment.geometry
        self.watchdog_s, self.goal, self.radius = watchdog_s, np.array([goal_m, 0.0]), radius_m
        self.faults = Faults()
        self.lock = threading.Lock()
        self.state, self.gait_id, self.params = State.IDLE, Gait.TROT, {}
        self.error, self.started, self.last_rx, self.watchdog_trips = 0.0, 0.0, time.monotonic(), 0
        self.targets = np.zeros(12)
        self.steering: PDSteering | None = None  # from SET_GAIT, updated per error angle as on the board
        self.offsets, self.last_stamp_ms = SteeringOffsets(), None
        self.truth: list[dict] = []
        self.estops = 0
        self._run: dict | None = None
        self.obs = self.backend.reset(0)
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)  # a full pty (nobody reading) drops frames, as a radio would
        self.master, self.slave_fd, self.port = master, slave, os.ttyname(slave)
        self.decoder = Decoder()

    # Serial side ----------------------------------------------------------------------
    def send(self, message: Message) -> None:
        if self.faults.active("drop"):
            return  # the radio link is gone, both ways
        frame = bytearray(message.encode())
        if self.faults.active("corrupt") and len(frame) > 3:
            frame[1] ^= 0x5A  # a flipped byte: the host's CRC rejects the frame
        with contextlib.suppress(OSError):  # includes BlockingIOError: the frame is lost
            os.write(self.master, bytes(frame))

    def serial_loop(self) -> None:
        while True:
            try:
                data = os.read(self.master, 512)
            except BlockingIOError:
                time.sleep(0.002)
                continue
            except OSError:
                time.sleep(0.05)
                continue
            if self.faults.active("silence") or self.faults.active("drop"):
                continue  # the radio link is out: nothing gets through
            for message in self.decoder.feed(data):
                with self.lock:
                    self.handle(message)

    def handle(self, m: Message) -> None:
        self.last_rx = time.monotonic()
        ack = Message(Type.ACK, m.seq, (int(m.type), m.seq))
        if m.type is Type.HELLO:  # whatever its version: the host learns which protocol this robot speaks
            self.send(Message(Type.VERSION, m.seq, (VERSION, FIRMWARE_VERSION, 12)))
        elif m.version != VERSION:
            self.send(Message(Type.NACK, m.seq, (int(m.type), m.seq, int(Nack.BAD_VERSION))))
            print(
                f"allibot.emulator: refused {m.type.name} of protocol {m.version}: this robot speaks {VERSION}",
                file=sys.stderr,
                flush=True,
            )
        elif m.type is Type.SET_GAIT:
            if self.state is State.RUNNING:
                self.send(Message(Type.NACK, m.seq, (int(m.type), m.seq, int(Nack.BAD_STATE))))
                return
            self.gait_id, self.params = gait_params(m)
            self.steering = PDSteering(**{name: self.params[name] for name in STEERING_FIELDS})
            self.send(ack)
        elif m.type is Type.START:
            self.state, self.started, self.error = State.RUNNING, time.monotonic(), 0.0
            self.offsets, self.last_stamp_ms = SteeringOffsets(), None
            if self.steering is not None:
                self.steering.reset()
            centroid = self.centroid()
            self._run = {"start_xy": centroid.tolist(), "start_t": self.backend_time(), "reached_t": None}
            self.send(ack)
        elif m.type in (Type.STOP, Type.ESTOP):
            self.state = State.STOPPED if m.type is Type.STOP else State.ESTOPPED
            self.estops += m.type is Type.ESTOP
            self.targets = np.zeros(12)
            self.close_run()
            # The 'operator' puts it back at the start before the robot acknowledges, so every
            # frame the host sees after the ack shows the robot at the start.
            self.obs = self.backend.reset(len(self.truth))
            self.send(ack)
        elif m.type is Type.HEARTBEAT:
            self.send(ack)
        elif m.type is Type.ERROR_ANGLE and self.steering is not None:
            self.error, stamp_ms = m.values
            # The rate's dt from the camera's timestamps, as the firmware takes it.
            dt = 0.0 if self.last_stamp_ms is None else (stamp_ms - self.last_stamp_ms) / 1000.0
            self.last_stamp_ms = stamp_ms
            self.offsets = self.steering.update(self.error, dt)

    # Body -----------------------------------------------------------------------------
    def centroid(self) -> np.ndarray:
        return 0.5 * (self.obs.red_xy + self.obs.green_xy)

    def backend_time(self) -> float:
        return self.obs.time

    def close_run(self) -> None:
        if self._run is not None:
            run, self._run = self._run, None
            start = np.array(run["start_xy"])
            run["end_t"], run["end_xy"] = self.backend_time(), self.centroid().tolist()
            # How far from the goal the run really ended: the host stops on its camera's view,
            # which may see the goal reached a millimetre before the true centroid is inside r.
            run["final_distance_m"] = float(np.linalg.norm(self.centroid() - self.goal))
            if run["reached_t"] is not None:
                run["speed_cm_s"] = (
                    100 * float(np.linalg.norm(self.goal - start)) / (run["reached_t"] - run["start_t"])
                )
            self.truth.append(run)

    def control_loop(self) -> None:
        gaits = {Gait.TROT: TrotGait(), Gait.ANGUILLIFORM: AnguilliformGait()}
        next_tick = time.monotonic()
        while True:
            next_tick += CONTROL_DT
            with self.lock:
                if self.state is State.RUNNING and time.monotonic() - self.last_rx > self.watchdog_s:
                    self.state, self.targets = State.WATCHDOG, np.zeros(12)
                    self.watchdog_trips += 1
                    self.close_run()
                    self.obs = self.backend.reset(len(self.truth))  # back at the start for the next run
                if self.state is State.RUNNING:
                    steer = self.offsets
                    if self.gait_id is Gait.ANGUILLIFORM:
                        steer = SteeringOffsets(body=steer.body)
                    t = time.monotonic() - self.started
                    self.targets = gaits[self.gait_id].targets(t, self.params, steer).as_degrees()
                self.backend.apply(ControlCommand(self.targets, self.error))
                # Under the lock: the serial thread resets the same MuJoCo data on STOP, and
                # stepping while it resets crashed the emulator (a segfault in libmujoco).
                self.obs = self.backend.advance(CONTROL_DT)
                if (
                    self._run is not None
                    and self._run["reached_t"] is None
                    and np.linalg.norm(self.centroid() - self.goal) <= self.radius
                ):
                    self._run["reached_t"] = self.backend_time()
            time.sleep(max(0.0, next_tick - time.monotonic()))

    def status_loop(self) -> None:
        while True:
            time.sleep(STATUS_DT)
            with self.lock:
                t = time.monotonic() - self.started if self.state is State.RUNNING else 0.0
                limits = self.geometry.joint_limits_deg
                joints = [int(round(v * 100)) for v in np.clip(self.targets, -limits, limits)]
                self.send(Message(Type.STATUS, 0, (int(self.state), t, self.watchdog_trips % 256, *joints)))


class CameraServer:
    def __init__(self, robot: EmulatedRobot, noise: float, fps: float = 30.0) -> None:
        self.robot, self.noise, self.fps = robot, noise, fps
        self.camera = PinholeCamera()
        marker_z = robot.geometry.link_height + robot.geometry.links[1].half_size[2]
        self.calibration = self.camera.calibration(marker_z)
        self.marker_z = marker_z
        self._jpeg = b""
        self._rng = np.random.default_rng(0)

    def render(self) -> np.ndarray:
        img = np.full((HEIGHT, WIDTH, 3), (120, 128, 135), np.uint8)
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
            img = np.clip(img + self._rng.normal(0, self.noise, img.shape), 0, 255).astype(np.uint8)
        return img

    def render_loop(self) -> None:
        while True:
            if not self.robot.faults.active("stall"):
                ok, jpeg = cv2.imencode(".jpg", self.render(), [cv2.IMWRITE_JPEG_QUALITY, 85])
                if ok:
                    self._jpeg = jpeg.tobytes()
            time.sleep(1.0 / self.fps)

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
                            jpeg = server._jpeg
                            if jpeg and jpeg is not last:
                                self.wfile.write(
                                    b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: "
                                    + str(len(jpeg)).encode()
                                    + b"\r\n\r\n"
                                    + jpeg
                                    + b"\r\n"
                                )
                                last = jpeg
                            time.sleep(0.005)
                    except (BrokenPipeError, ConnectionResetError):
                        return
                reply, code = {}, 200
                if url.path == "/fault":
                    q = parse_qs(url.query)
                    server.robot.faults.set(q["kind"][0], float(q.get("seconds", ["2"])[0]))
                    reply = {"ok": True}
                elif url.path == "/truth":
                    with server.robot.lock:
                        reply = {
                            "runs": server.robot.truth,
                            "state": server.robot.state.name,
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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m allibot.emulator", description=__doc__.splitlines()[0])
    parser.add_argument("overrides", nargs="*", help="config overrides for the simulated robot (terrain=slip ...)")
    parser.add_argument("--port", type=int, default=0, help="camera HTTP port on 127.0.0.1 (0: any free one)")
    parser.add_argument("--noise", type=float, default=3.0, help="camera pixel noise (std, 0-255)")
    parser.add_argument("--watchdog", type=float, default=0.5, help="seconds without a frame before the safe pose")
    parser.add_argument("--goal", type=float, default=1.0, help="goal distance (m), for the ground truth")
    parser.add_argument("--radius", type=float, default=0.05, help="acceptance radius (m), for the ground truth")
    parser.add_argument(
        "--calibration",
        type=Path,
        default=None,
        help="where to write the camera calibration (default: a temp folder)",
    )
    args = parser.parse_args(argv)
    try:
        preflight(["mode=evaluate", *args.overrides])  # the same one-line check as python -m allibot
    except ConfigError as exc:
        exit_with("allibot.emulator", str(exc))
    robot = EmulatedRobot(args.overrides, args.watchdog, args.goal, args.radius)
    camera = CameraServer(robot, args.noise)
    if args.calibration is None:  # not into the user's working tree; removed when the emulator exits
        scratch = tempfile.TemporaryDirectory(prefix="allibot-emulator-")
        args.calibration = Path(scratch.name) / "calibration.json"
    camera.calibration.save(args.calibration)
    http = ThreadingHTTPServer(("127.0.0.1", args.port), camera.handler())
    for target in (
        robot.serial_loop,
        robot.control_loop,
        robot.status_loop,
        camera.render_loop,
        http.serve_forever,
    ):
        threading.Thread(target=target, daemon=True).start()
    print(f"serial: {robot.port}", flush=True)
    print(f"camera: http://127.0.0.1:{http.server_address[1]}/stream.mjpg", flush=True)
    print(f"calibration: {args.calibration.resolve()}", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
