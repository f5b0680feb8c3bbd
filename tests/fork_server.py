"""A process that has imported allibot's heavy dependencies once and forks a child per command.

    python tests/fork_server.py SOCKET

The tests run ``python -m allibot ...`` about a hundred times; each new interpreter spends most of
its first seconds importing Ax, torch and MLflow. This server imports them once, then for each
request on the Unix socket ``SOCKET`` forks a child that becomes that command: its own process,
argv, working folder, environment, standard streams (the caller's file descriptors, passed over
the socket) and exit code, so a test stays black-box (tests/allibot_cli.py is the client).

Protocol, one JSON line each way: the request ``{"argv": [...], "cwd": ..., "env": {...}}`` comes
with three file descriptors (stdin, stdout, stderr); ``argv[0]`` is ``-m`` and a module, or a
script's path, or ``-c`` and code, as after ``python``. The server answers ``{"pid": N}`` once the child runs and
``{"returncode": R}`` when it ends (negative: killed by signal ``-R``, as ``subprocess`` says).

Fork safety: the server only imports, and never starts a thread or runs a computation, so a child
starts from a single-threaded process, as a new interpreter does. The server ends when its parent
(the test process) does.
"""

from __future__ import annotations

import array
import atexit
import contextlib
import ctypes
import gc
import json
import os
import runpy
import selectors
import signal
import socket
import sys
import threading
import traceback
from typing import NoReturn

# What ``python -m allibot`` imports on its way to a result: loading them here is the saving.
PRELOAD = (
    "allibot.cli.app",
    "allibot.cli.evaluate",
    "allibot.optim.run",
    "allibot.optim.ax_loop",
    "allibot.sim2real.calibration",
    "allibot.tracking.mlflow_tracker",
    "allibot.report.study",
    "ax.api.client",
    "botorch",
    "mlflow",
    "mujoco",
    "pybullet",
    "matplotlib.pyplot",
)
FDS = 3  # stdin, stdout, stderr


def preload() -> None:
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    assert threading.active_count() == 1, threading.enumerate()  # forking must copy one thread
    ctypes.CDLL(None).fflush(None)  # what C printed on import (pybullet) is not every child's output
    gc.freeze()  # a child's collections skip what it inherited, so they do not copy those pages


def receive(conn: socket.socket) -> tuple[dict, list[int]]:
    """One request: its JSON line and the three descriptors that came with it."""
    data, fds = b"", []
    while not data.endswith(b"\n"):
        chunk, ancillary, _, _ = conn.recvmsg(1 << 20, socket.CMSG_SPACE(FDS * array.array("i").itemsize))
        if not chunk:
            raise ConnectionError("the client left before its request was complete")
        data += chunk
        for level, kind, payload in ancillary:
            if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
                fds.extend(array.array("i", payload[: len(payload) - len(payload) % 4]))
    return json.loads(data), fds


def become(request: dict, fds: list[int], keep_closed: list[socket.socket]) -> None:
    """In the child: turn into the requested command (returns to run it at top level)."""
    for sock in keep_closed:
        sock.close()
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
        os.close(fd)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    sys.stdin = open(0, encoding="utf-8", closefd=False)  # noqa: SIM115 (the process's own streams)
    sys.stdout = open(1, "w", encoding="utf-8", closefd=False)  # noqa: SIM115
    sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", buffering=1, closefd=False)  # noqa: SIM115
    sys.__stdout__, sys.__stderr__, sys.__stdin__ = sys.stdout, sys.stderr, sys.stdin


def serve(path: str) -> dict | None:
    """Accept requests until the parent ends; in a child, return its request to run."""
    parent = os.getppid()
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path + ".new")
    server.listen(16)
    os.rename(path + ".new", path)  # the client waits for this name: here, requests are served
    waiting: dict[int, socket.socket] = {}  # child pid -> its client's connection
    selector = selectors.DefaultSelector()
    selector.register(server, selectors.EVENT_READ)
    while os.getppid() == parent:
        for _ in selector.select(timeout=0.02):
            conn, _ = server.accept()
            try:
                request, fds = receive(conn)
            except (ConnectionError, ValueError):
                conn.close()
                continue
            pid = os.fork()
            if pid == 0:
                selector.close()
                become(request, fds, [server, conn, *waiting.values()])
                return request
            for fd in fds:
                os.close(fd)
            conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
            waiting[pid] = conn
        while waiting:
            pid, status = os.waitpid(-1, os.WNOHANG)
            if pid == 0:
                break
            conn = waiting.pop(pid)
            with contextlib.suppress(OSError):  # the client gave up waiting (its timeout)
                conn.sendall(json.dumps({"returncode": os.waitstatus_to_exitcode(status)}).encode() + b"\n")
            conn.close()
    for pid in waiting:
        os.kill(pid, signal.SIGKILL)
    return None


def run(request: dict) -> NoReturn:
    """Run the command as ``python ARGV`` would, in this (child) process, and exit as it would.

    The one difference: the interpreter's module-by-module teardown is skipped (after the exit
    handlers and flushing the streams), because in a child of this large process it would touch,
    and so copy, every page it inherited."""
    argv = request["argv"]
    try:
        if argv[0] == "-c":
            sys.argv = ["-c", *argv[2:]]
            sys.path[0] = ""
            exec(compile(argv[1], "<string>", "exec"), {"__name__": "__main__", "__builtins__": __builtins__})
        elif argv[0] == "-m":
            sys.argv = [argv[1], *argv[2:]]
            sys.path[0] = os.getcwd()
            runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
        else:
            sys.argv = list(argv)
            sys.path[0] = os.path.dirname(os.path.abspath(argv[0]))
            runpy.run_path(argv[0], run_name="__main__")
        code = 0
    except SystemExit as exc:
        code = exc.code
    except KeyboardInterrupt:
        traceback.print_exc()
        leave(-signal.SIGINT)
    except BaseException:
        sys.excepthook(*sys.exc_info())
        code = 1
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    leave(code)


def leave(code: int) -> NoReturn:
    """Exit as the interpreter does (threads joined, exit handlers run, streams flushed), without
    its teardown; a negative code ends the process by that signal, as an uncaught Ctrl-C does."""
    threading._shutdown()
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    if code < 0:
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
    os._exit(code & 0xFF)


if __name__ == "__main__":
    preload()
    job = serve(sys.argv[1])
    if job is not None:
        run(job)
