"""Real servers for the tracking tests: ``mlflow server`` / ``mlflow ui``, PostgreSQL, headless Chromium,
and the emulated robot as a backend.

Each is the real program on 127.0.0.1 on a free port, started as a user would start it
(``.ci/run`` installs Debian's ``chromium`` and ``postgresql``). Timeouts are generous:
a loaded machine makes these slower, not red.
"""

from __future__ import annotations

import contextlib
import html
import json
import os
import pwd
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from tests.emulator_process import emulator_process

POSTGRES_BIN = Path("/usr/lib/postgresql/15/bin")
START_TIMEOUT_S = 240.0
CHROMIUM_FLAGS = [  # headless, and no calls home: the machine's network is closed
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(check, proc: subprocess.Popen, what: str, log: Path) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"{what} exited with {proc.returncode}:\n{log.read_text()[-3000:]}")
        if check():
            return
        time.sleep(0.2)
    raise TimeoutError(f"{what} did not come up in {START_TIMEOUT_S:.0f} s:\n{log.read_text()[-3000:]}")


def answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=2):
            return True
    except OSError:
        return False


class MlflowServer:
    """``mlflow server`` (or ``mlflow ui`` with ``command="ui"``) on 127.0.0.1, in its own process group.

    ``app_name``: ``--app-name`` (``basic-auth``: every request but ``/health`` needs a user), with
    ``env`` added to the server's environment (``MLFLOW_AUTH_CONFIG_PATH``)."""

    def __init__(
        self,
        backend_uri: str,
        artifacts: Path,
        log: Path,
        cwd: Path | None = None,
        command="server",
        app_name: str | None = None,
        env: dict[str, str] | None = None,
    ):
        self.backend_uri, self.artifacts, self.log, self.cwd, self.command = (
            backend_uri,
            artifacts,
            log,
            cwd,
            command,
        )
        self.app_name, self.env = app_name, env
        self.port = free_port()
        self.proc: subprocess.Popen | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> MlflowServer:
        args = [sys.executable, "-m", "mlflow", self.command, "--backend-store-uri", self.backend_uri]
        args += ["--artifacts-destination", str(self.artifacts), "--host", "127.0.0.1", "--port", str(self.port)]
        args += ["--workers", "1"] + (["--app-name", self.app_name] if self.app_name else [])
        env = {**os.environ, **self.env} if self.env else None
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                args, cwd=self.cwd, env=env, stdout=log, stderr=log, start_new_session=True
            )
        _wait_for(lambda: answers(f"{self.url}/health"), self.proc, f"mlflow {self.command}", self.log)
        return self

    def kill(self) -> None:
        """SIGKILL to the whole group (the server and its workers): a crash, nothing cleaned up."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=60)
        self.proc = None

    def __enter__(self) -> MlflowServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.kill()


class Postgres:
    """A throw-away PostgreSQL cluster in a temporary directory on 127.0.0.1.

    PostgreSQL refuses to run as root: as root, the cluster is made and run as ``nobody``."""

    def __init__(self, log: Path) -> None:
        self.log = log
        self.port = free_port()
        self.data = Path(tempfile.mkdtemp(prefix="allibot-pg-"))
        self.proc: subprocess.Popen | None = None

    @property
    def uri(self) -> str:
        return f"postgresql://allibot@127.0.0.1:{self.port}/allibot"

    def _as_owner(self) -> dict:
        if os.geteuid() != 0:
            return {}
        nobody = pwd.getpwnam("nobody")
        return {"user": nobody.pw_uid, "group": nobody.pw_gid, "extra_groups": []}

    def start(self) -> Postgres:
        owner = self._as_owner()
        if owner:
            os.chown(self.data, owner["user"], owner["group"])
        cluster = self.data / "cluster"
        with open(self.log, "a") as log:
            run = {"stdout": log, "stderr": log, "check": True, "timeout": START_TIMEOUT_S, "cwd": self.data}
            subprocess.run(
                [POSTGRES_BIN / "initdb", "-D", cluster, "-U", "allibot", "--auth=trust", "-E", "UTF8"],
                **run,
                **owner,
            )
            self.proc = subprocess.Popen(
                [
                    POSTGRES_BIN / "postgres",
                    "-D",
                    cluster,
                    "-h",
                    "127.0.0.1",
                    "-p",
                    str(self.port),
                    "-k",
                    self.data,
                ],
                stdout=log,
                stderr=log,
                cwd=self.data,
                start_new_session=True,
                **owner,
            )
            _wait_for(self._ready, self.proc, "postgres", self.log)
            subprocess.run(
                [POSTGRES_BIN / "createdb", "-h", "127.0.0.1", "-p", str(self.port), "-U", "allibot", "allibot"],
                **run,
                **owner,
            )
        return self

    def _ready(self) -> bool:
        args = [POSTGRES_BIN / "pg_isready", "-h", "127.0.0.1", "-p", str(self.port), "-U", "allibot"]
        return subprocess.run(args, capture_output=True).returncode == 0

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # fast shutdown
            self.proc.wait(timeout=120)
        shutil.rmtree(self.data, ignore_errors=True)

    def __enter__(self) -> Postgres:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def visible_text(dom: str) -> str:
    """A rendered page's text, as a person reads it (scripts, styles and tags dropped)."""
    body = re.sub(r"<(script|style)\b.*?</\1>", " ", dom, flags=re.S)
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", " ", body)))


def chromium(url: str, profile: Path, screenshot: Path, budget_ms: int = 20_000) -> str:
    """The page as Debian's headless Chromium renders it after ``budget_ms`` of virtual time: its DOM,
    with a PNG of it written to ``screenshot`` from the same load."""
    browser = shutil.which("chromium")
    assert browser, "Debian's chromium is not installed (.ci/run installs it)"
    args = [browser, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}"]
    args += ["--window-size=1600,1000", f"--screenshot={screenshot}", "--dump-dom", url]
    page = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert page.returncode == 0 and screenshot.exists(), page.stderr[-2000:]
    return page.stdout


class Browser:
    """Debian's headless Chromium driven as a person uses it: open a URL, click what is on screen, read
    the page. Spoken to over the DevTools protocol on a pipe (``--remote-debugging-pipe``): no port, no
    library.

    ``profile`` is its ``--user-data-dir``: a new folder is a new user's browser (empty local storage);
    the same folder again is that user's browser again (``close`` leaves its storage written). Every
    wait polls the page for up to ``START_TIMEOUT_S``: a loaded machine makes it slower, not red."""

    def __init__(self, profile: Path, log: Path) -> None:
        self.profile, self.log = profile, log
        self.proc: subprocess.Popen | None = None
        self._session: str | None = None
        self._last_id = 0
        self._unread = b""

    def __enter__(self) -> Browser:
        browser = shutil.which("chromium")
        assert browser, "Debian's chromium is not installed (.ci/run installs it)"
        args = [browser, *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}", "--remote-debugging-pipe"]
        args += ["--window-size=1600,1000", "about:blank"]
        # Chromium reads the protocol on fd 3 and writes it on fd 4: the shell puts our pipes there.
        shell = 'exec "$@" 3<&0 4>&1 </dev/null >/dev/null'
        with open(self.log, "a") as log:
            self.proc = subprocess.Popen(
                ["sh", "-c", shell, "sh", *args],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=log,
                start_new_session=True,
            )
        target = self._call("Target.createTarget", url="about:blank")["targetId"]
        self._session = self._call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Quit as a person closes the browser (its local storage written to the profile)."""
        if self.proc is None:
            return
        with contextlib.suppress(OSError, RuntimeError, TimeoutError, subprocess.TimeoutExpired):
            self._call("Browser.close", in_page=False)  # its reply may be lost as it exits
            self.proc.wait(timeout=START_TIMEOUT_S)
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=60)
        for pipe in (self.proc.stdin, self.proc.stdout):
            if pipe is not None:
                pipe.close()
        self.proc = None

    def open(self, url: str) -> None:
        """Start loading ``url``, as typed in the address bar; ``wait_for`` what it should show."""
        self._call("Page.navigate", url=url)

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page."""
        reply = self._call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in reply:
            raise RuntimeError(f"{expression}: {reply['exceptionDetails'].get('text')}")
        return reply["result"].get("value")

    def text(self) -> str:
        """The page's text as a person reads it."""
        return self.evaluate("document.body ? document.body.innerText : ''") or ""

    def wait_for(self, expression: str, what: str) -> Any:
        """The first truthy value of ``expression``, polled; fails naming ``what``, the page's text and the
        last error. A page still loading (no document to ask yet) counts as not yet."""
        deadline = time.monotonic() + START_TIMEOUT_S
        error = ""
        while time.monotonic() < deadline:
            try:
                if value := self.evaluate(expression):
                    return value
            except RuntimeError as exc:  # the document went away mid-navigation
                error = f" (last error: {exc})"
            time.sleep(0.25)
        raise AssertionError(f"never {what} in {START_TIMEOUT_S:.0f} s{error}; the page: {self.text()[-2000:]}")

    def click(self, selector: str, text: str | None = None) -> None:
        """A mouse click at the centre of the first element matching the CSS ``selector`` (and reading
        ``text``, if given), once it is on screen: what a person's click there reaches, not a script's
        ``element.click()``."""
        find = (
            f"[...document.querySelectorAll({json.dumps(selector)})]"
            f".find(e => {json.dumps(text)} === null || e.innerText.trim() === {json.dumps(text)})"
        )
        shown = selector if text is None else f"{selector} reading {text!r}"
        # Found and measured in one step: a page still rendering may replace the element between two.
        x, y = self.wait_for(
            f"(() => {{ const e = {find}; if (!e) return null; e.scrollIntoView({{block: 'center'}});"
            " const r = e.getBoundingClientRect();"
            " return r.width && r.height ? [r.x + r.width / 2, r.y + r.height / 2] : null; })()",
            f"shown: {shown}",
        )
        for kind in ("mousePressed", "mouseReleased"):
            self._call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)

    def _call(self, method: str, in_page: bool = True, **params: Any) -> dict:
        """One protocol command to the page (once attached) or, ``in_page`` False, the browser; its result."""
        assert self.proc is not None and self.proc.stdin is not None
        self._last_id += 1
        message: dict[str, Any] = {"id": self._last_id, "method": method, "params": params}
        if in_page and self._session is not None:
            message["sessionId"] = self._session
        self.proc.stdin.write(json.dumps(message).encode() + b"\0")
        self.proc.stdin.flush()
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._last_id:  # not an event, nor an earlier command's reply
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error'].get('message')}")
                return reply["result"]

    def _read(self, deadline: float) -> dict:
        """The next message from Chromium (each ends with a NUL byte)."""
        assert self.proc is not None and self.proc.stdout is not None
        while b"\0" not in self._unread:
            wait = deadline - time.monotonic()
            if wait <= 0:
                raise TimeoutError(f"chromium did not answer in {START_TIMEOUT_S:.0f} s")
            if select.select([self.proc.stdout], [], [], wait)[0]:
                chunk = os.read(self.proc.stdout.fileno(), 1 << 16)
                if not chunk:
                    raise RuntimeError(f"chromium exited:\n{self.log.read_text()[-3000:]}")
                self._unread += chunk
        message, _, self._unread = self._unread.partition(b"\0")
        return json.loads(message)


@contextlib.contextmanager
def emulated_robot(folder: Path, goal_m: float) -> Iterator[list[str]]:
    """``backend=robot`` on the emulator running the firmware's Python mirror: the overrides that use it.
    Its runs take their time in the emulator's real time, whatever the machine's speed."""
    with emulator_process(folder, "mirror", goal_m) as emu:
        yield [
            "backend=robot",
            f"backend.port={emu['serial']}",
            f"backend.camera={emu['camera']}",
            f"backend.floor_map={emu['floor_map']}",
            f"backend.clock={emu['clock']}",
            "backend.interactive=false",
            f"task.goal_distance_m={goal_m}",
        ]
