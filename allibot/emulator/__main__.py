"""``python -m allibot.emulator [--firmware mirror|avr] [overrides ...]``: see the package's docstring."""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from http.server import ThreadingHTTPServer
from pathlib import Path

import allibot.emulator
from allibot.config.preflight import preflight
from allibot.core.errors import ConfigError, exit_with
from allibot.emulator.camera import CameraServer
from allibot.emulator.firmware import AvrFirmware, Firmware, MirrorFirmware
from allibot.emulator.robot import EmulatedRobot
from allibot.hardware.avr_session import AvrSession
from allibot.hardware.firmware_build import FIRMWARE, ToolMissing, build
from allibot.hardware.protocol import WATCHDOG_S
from allibot.robot.geometry import RobotGeometry

TOOL = "allibot.emulator"


def avr_firmware(scratch: Path) -> AvrFirmware:
    """``firmware/allibot`` built now into ``scratch`` and booted in simavr; a missing tool is one line."""
    try:
        built = build(FIRMWARE / "allibot", scratch)
    except ToolMissing as exc:
        exit_with(TOOL, f"--firmware avr: {exc}")
    except subprocess.CalledProcessError as exc:
        exit_with(TOOL, f"--firmware avr: building firmware/allibot failed ({Path(exc.cmd[0]).name})")
    return AvrFirmware(AvrSession(built.simulator, built.elf, built.sizes.free_ram_start))


def main(argv: list[str] | None = None) -> None:
    doc = allibot.emulator.__doc__ or ""
    parser = argparse.ArgumentParser(prog=f"python -m {TOOL}", description=doc.splitlines()[0])
    parser.add_argument("overrides", nargs="*", help="config overrides for the simulated robot (terrain=slip ...)")
    parser.add_argument(
        "--firmware",
        choices=("mirror", "avr"),
        default="mirror",
        help="the robot's firmware: its Python mirror, or allibot.elf built and run in simavr",
    )
    parser.add_argument("--port", type=int, default=0, help="camera HTTP port on 127.0.0.1 (0: any free one)")
    parser.add_argument("--noise", type=float, default=3.0, help="camera pixel noise (std, 0-255)")
    parser.add_argument(
        "--watchdog",
        type=float,
        default=WATCHDOG_S,
        help="mirror only: s without a frame from its host before the safe pose, and the robot is free",
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="in lock-step with a host on the clock: at most this many simulated s per wall s (0: no limit)",
    )
    parser.add_argument("--goal", type=float, default=1.0, help="goal distance (m), for the ground truth")
    parser.add_argument("--radius", type=float, default=0.05, help="acceptance radius (m), for the ground truth")
    parser.add_argument(
        "--floor-map",
        type=Path,
        default=None,
        help="where to write the camera's floor map (default: a temp folder)",
    )
    args = parser.parse_args(argv)
    if args.speed < 0:
        parser.error(f"--speed: {args.speed:g} is negative; allowed: 0 (no limit) or more")
    try:  # the same one-line check as python -m allibot, a calibration=<file> applied
        config, *_ = preflight(["mode=evaluate", *args.overrides])
    except ConfigError as exc:
        exit_with(TOOL, str(exc))
    # Not in the user's working tree; removed when the emulator exits.
    scratch = tempfile.TemporaryDirectory(prefix="allibot-emulator-")

    def make_firmware(geometry: RobotGeometry) -> Firmware:
        if args.firmware == "avr":
            return avr_firmware(Path(scratch.name) / "firmware")
        return MirrorFirmware(args.watchdog, geometry.joint_limits_deg)

    clock_file = Path(scratch.name) / "clock"
    robot = EmulatedRobot(config, make_firmware, args.goal, args.radius, clock_file, args.speed)
    camera = robot.camera = CameraServer(robot, args.noise)
    if args.floor_map is None:
        args.floor_map = Path(scratch.name) / "floor_map.json"
    camera.floor_map.save(args.floor_map)
    http = ThreadingHTTPServer(("127.0.0.1", args.port), camera.handler())
    for target in (robot.control_loop, http.serve_forever):
        threading.Thread(target=target, daemon=True).start()
    # Stopped by SIGTERM (a test's, a service manager's) as by Ctrl-C: the scratch folder goes.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    try:
        print(f"serial: {robot.port}", flush=True)
        print(f"camera: http://127.0.0.1:{http.server_address[1]}/stream.mjpg", flush=True)
        print(f"floor_map: {args.floor_map.resolve()}", flush=True)
        print(f"clock: {clock_file}", flush=True)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        scratch.cleanup()
        sys.stderr.flush()
        # Out at once: finalizing the interpreter under the running threads (MuJoCo's step, the
        # camera's) aborted it in their C++ frames ("terminate called without an active exception").
        os._exit(0)


if __name__ == "__main__":
    main()
