"""The operator's live page (``tracking.live=true``): the run as it happens, in a browser on this machine.

A small HTTP server on 127.0.0.1 only, in a daemon thread, serves one page that polls
``/state.json`` and draws: a top view of the course (the goal and its
radius, the two markers as the camera or the simulator reports them, the heading, the
path so far), what the camera sees (``/camera.jpg``: the robot's overhead camera, or the simulated
robot rendered; ``allibot.tracking.live_camera``), the current point (trial, parameters, run, elapsed
time), the best-so-far curve, and the last fault. Once the run has ended it says so, links the run's
videos (``/video/best.mp4``, ``/video/baseline.mp4``) and stays up for ``tracking.live_linger_s``.
It answers GET only: nothing on it can change the run (Ctrl-C in the terminal stays the one way to
stop it, through the emergency stop).
"""

from __future__ import annotations

import contextlib
import json
import math
import threading
import time
from collections.abc import Callable, Mapping
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from allibot.config.schema import TrackingConfig
from allibot.core.errors import TrackingError
from allibot.core.interfaces import Observation
from allibot.core.progress import Progress
from allibot.record.results import BASELINE_VIDEO, BEST_VIDEO
from allibot.tracking import messages
from allibot.tracking.events import EpisodeFinished, PointStarted, RunListener
from allibot.tracking.live_camera import LiveCamera

PAGE = Path(__file__).with_name("live.html")
HOST = "127.0.0.1"  # the operator's own machine: nothing to bind on a network
PATH_POINTS = 2000  # kept of the path so far (every tick until then, then every other one)


class LiveState:
    """What the page shows, written by the optimization's thread, read by the server's."""

    def __init__(self, goal_xy: tuple[float, float], radius_m: float) -> None:
        self._lock = threading.Lock()
        self._repeats, self._runs = 0, 0
        self._state: dict[str, Any] = {
            "point": None,
            "params": {},
            "run": None,
            "started": None,
            "best_so_far": [],
            "last_fault": None,
            "goal": list(goal_xy),
            "radius_m": radius_m,
            "red": None,
            "green": None,
            "heading_deg": None,
            "path": [],
            "time_s": 0.0,
            "camera_frames": 0,
            "camera_failure": None,
            "finished": None,
            "videos": [],
            "updates": 0,
        }

    def point_started(
        self, label: str, params: Mapping[str, float], repeats: int, best_so_far: list[float | None]
    ) -> None:
        self._repeats, self._runs = repeats, 0
        self._set(point=label, params=dict(params), started=time.monotonic(), best_so_far=list(best_so_far))

    def tick(self, time_s: float, red_xy: Any, green_xy: Any) -> None:
        """One camera frame (or simulator tick): markers, heading, and the path of their midpoint.
        A clock that starts again is the next run (a retry counts as one)."""
        with self._lock:
            if self._runs == 0 or time_s < self._state["time_s"]:
                self._runs += 1
                self._state.update(path=[], run=f"{self._runs} of {self._repeats}")
            self._state["time_s"] = time_s
            self._state["updates"] += 1
            if red_xy is None or green_xy is None:
                self._state.update(red=None, green=None, heading_deg=None)
                return
            red, green = [float(v) for v in red_xy], [float(v) for v in green_xy]
            heading = math.degrees(math.atan2(red[1] - green[1], red[0] - green[0]))
            path = self._state["path"]
            path.append([(red[0] + green[0]) / 2, (red[1] + green[1]) / 2])
            if len(path) > PATH_POINTS:
                del path[::2]
            self._state.update(red=red, green=green, heading_deg=heading)

    def fault(self, reason: str) -> None:
        self._set(last_fault=reason)

    def camera_frame(self, number: int, failure: str | None) -> None:
        """Pictures up to ``number`` were taken; ``failure``: why no more will be."""
        with self._lock:
            if (number, failure) == (self._state["camera_frames"], self._state["camera_failure"]):
                return
        self._set(camera_frames=number, camera_failure=failure)

    def finished(self, how: str, videos: list[str]) -> None:
        """The run has ended (``how``: its status); ``videos`` the names served under ``/video/``."""
        self._set(finished=how, videos=list(videos))

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            state = {**self._state, "path": list(self._state["path"])}
        started = state.pop("started")
        state["elapsed_s"] = None if started is None else time.monotonic() - started
        return state

    def _set(self, **fields: Any) -> None:
        with self._lock:
            self._state.update(fields)
            self._state["updates"] += 1


class LivePage:
    """Serves ``LiveState`` on ``http://127.0.0.1:<port>/`` until ``close``: GET only, nothing on
    the page can change the run. ``port`` is ``tracking.live_port`` (0 takes a free one, which
    ``url`` says); a port that cannot be served raises ``TrackingError`` naming that key.
    ``camera()`` is the newest JPEG (``/camera.jpg``), ``video(name)`` the bytes of a video the
    state lists (``/video/<name>``), None for one it does not."""

    def __init__(
        self,
        state: LiveState,
        port: int,
        camera: Callable[[], bytes | None],
        video: Callable[[str], bytes | None],
    ) -> None:
        page = PAGE.read_bytes()

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (the http.server name)
                path = self.path.split("?", 1)[0]
                if path == "/state.json":
                    self._send(json.dumps(state.snapshot()).encode(), "application/json")
                elif path in ("/", "/index.html"):
                    self._send(page, "text/html; charset=utf-8")
                elif path == "/camera.jpg" and (jpeg := camera()) is not None:
                    self._send(jpeg, "image/jpeg")
                elif path.startswith("/video/") and (body := video(path.removeprefix("/video/"))) is not None:
                    self._send(body, "video/mp4")
                else:
                    self.send_error(404)

            def _send(self, body: bytes, kind: str) -> None:
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Cache-Control", "no-store")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args: Any) -> None:  # the terminal is for progress lines
                pass

        try:
            self.server = ThreadingHTTPServer((HOST, port), Handler)
        except OSError as exc:
            raise TrackingError(f"tracking.live_port: cannot serve on {HOST}:{port} ({exc.strerror})") from None
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, name="live-page", daemon=True)
        self.thread.start()

    @property
    def url(self) -> str:
        host, port = self.server.server_address[:2]
        return f"http://{host}:{port}/"

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


class LiveView(RunListener):
    """The live page as a subscriber (``tracking.live=true``): serves ``state`` on ``port`` and
    follows every tick.

    **Arguments**: ``goal_xy`` (m, course frame) and ``radius_m`` the goal and its acceptance
    radius (``task``), ``tracking`` its port (``live_port``) and how long it lingers
    (``live_linger_s``), ``budget`` K_E
    (``optimizer.max_evaluations``) for the trial labels, ``run_dir`` whose videos it links. It shows
    the markers of one engine only (with several workers, the first); a failed run's reason is shown
    as the last fault. ``watch(camera, slope_deg)`` gives it the pictures of the run's engine at its
    own slope (``slope``; with ``optimizer.context`` other slopes' points show no picture).

    **End**: ``close`` (the run's end) stops the pictures and marks the page finished; ``linger``
    keeps it served ``live_linger_s`` more (Ctrl-C ends it), ``shutdown`` stops serving it.
    """

    follows_ticks = True

    def __init__(
        self, goal_xy: tuple[float, float], radius_m: float, tracking: TrackingConfig, budget: int, run_dir: Path
    ) -> None:
        self.state = LiveState(goal_xy, radius_m)
        self.run_dir, self.budget, self.linger_s = run_dir, budget, tracking.live_linger_s
        self.camera: LiveCamera | None = None
        self._slope_deg: float | None = None
        self._showing = False
        self._videos: list[str] = []
        self.page = LivePage(self.state, tracking.live_port, self._jpeg, self._video)

    @property
    def url(self) -> str:
        return self.page.url

    def watch(self, camera: LiveCamera, slope_deg: float) -> None:
        self.camera, self._slope_deg = camera, slope_deg

    def point_started(self, event: PointStarted) -> None:
        point = event.point
        label = messages.label(point, self.budget)
        self._showing = point.slope_deg is None or point.slope_deg == self._slope_deg
        self.state.point_started(label, point.tuned, point.repeats, event.result.best_so_far())

    def tick(self, obs: Observation) -> None:
        self.state.tick(obs.time, obs.red_xy, obs.green_xy)
        if self.camera is not None and self._showing:
            self.camera.tick(obs)
            self._count_frames()

    def episode_finished(self, event: EpisodeFinished) -> None:
        if event.speed_cm_s is None:
            self.state.fault(messages.fault(event.point, self.budget, event.run, event.reason))

    def close(self) -> None:
        """The run has ended: no more pictures (their engines close next), the last one still shown;
        the page stays up."""
        self._showing = False
        if self.camera is not None:
            self.camera.close()
            self._count_frames()
        self.state.finished("ended", [])

    def linger(self, how: str, progress: Progress) -> None:
        """Mark the page ``how`` the run ended, with the run's videos linked, and keep serving it for
        ``tracking.live_linger_s`` (0: not at all), or until Ctrl-C."""
        self._videos = [name for name in (BEST_VIDEO, BASELINE_VIDEO) if (self.run_dir / name).is_file()]
        self.state.finished(how, self._videos)
        if self.linger_s <= 0:
            return
        progress.log(messages.live_page_lingers(self.url, how, self.linger_s))
        with contextlib.suppress(KeyboardInterrupt):  # the operator is done with the page
            time.sleep(self.linger_s)

    def _count_frames(self) -> None:
        """The camera draws on its own thread: the count the page sees is caught up at each tick."""
        self.state.camera_frame(self.camera.frames, self.camera.failure)

    def shutdown(self) -> None:
        self.page.close()

    def _jpeg(self) -> bytes | None:
        camera = self.camera
        return None if camera is None else camera.jpeg()

    def _video(self, name: str) -> bytes | None:
        return (self.run_dir / name).read_bytes() if name in self._videos else None
