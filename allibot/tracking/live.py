"""The operator's live page (``tracking.live=true``): the run as it happens, in a browser on this machine.

A small HTTP server on 127.0.0.1 only, in a daemon thread, serves one page that polls
``/state.json`` and draws: a top view of the course (the goal and its
radius, the two markers as the camera or the simulator reports them, the heading, the
path so far), the current point (trial, parameters, run, elapsed time), the best-so-far
curve, and the last fault. It answers GET only: nothing on it can change the run (Ctrl-C
in the terminal stays the one way to stop it, through the emergency stop).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Mapping
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from allibot.core.errors import TrackingError
from allibot.core.interfaces import Observation
from allibot.tracking import messages
from allibot.tracking.events import EpisodeFinished, PointStarted, RunListener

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
    ``url`` says); a port that cannot be served raises ``TrackingError`` naming that key."""

    def __init__(self, state: LiveState, port: int) -> None:
        page = PAGE.read_bytes()

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (the http.server name)
                if self.path == "/state.json":
                    self._send(json.dumps(state.snapshot()).encode(), "application/json")
                elif self.path in ("/", "/index.html"):
                    self._send(page, "text/html; charset=utf-8")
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
    radius (``task``), ``port`` (``tracking.live_port``), ``budget`` K_E
    (``optimizer.max_evaluations``) for the trial labels. It shows the markers of one engine
    only (with several workers, the first); a failed run's reason is shown as the last fault.
    """

    follows_ticks = True

    def __init__(self, goal_xy: tuple[float, float], radius_m: float, port: int, budget: int) -> None:
        self.state = LiveState(goal_xy, radius_m)
        self.page = LivePage(self.state, port)
        self.budget = budget

    @property
    def url(self) -> str:
        return self.page.url

    def point_started(self, event: PointStarted) -> None:
        point = event.point
        label = messages.label(point, self.budget)
        self.state.point_started(label, point.tuned, point.repeats, event.result.best_so_far())

    def tick(self, obs: Observation) -> None:
        self.state.tick(obs.time, obs.red_xy, obs.green_xy)

    def episode_finished(self, event: EpisodeFinished) -> None:
        if event.speed_cm_s is None:
            self.state.fault(messages.fault(event.point, self.budget, event.run, event.reason))

    def close(self) -> None:
        self.page.close()
