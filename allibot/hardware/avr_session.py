"""The built firmware on a simulated ATmega328P, stepped in simulated time from Python.

The simulator is ``firmware/simavr/allibot_sim``, a program of its own that links
libsimavr (GPL-3); this module only starts it and exchanges text lines with it over
pipes, so no GPL code is linked into allibot (docs/hardware.md). Each ``step`` hands it
the bytes that reached the robot's serial port and the simulated time to run; it returns
what the firmware sent back, the servo pulse widths on its pins, the worst loop time so
far and the peak stack.
"""

from __future__ import annotations

import math
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from allibot.hardware.protocol import Decoder, Gait, Message, Type, set_gait

F_CPU = 16_000_000
SERVO_CENTER_US, US_PER_DEGREE = 1500.0, 1000.0 / 90.0  # as allibot.ino's write_servos (kSign 1, kZero 90)


class AvrError(RuntimeError):
    """The simulated firmware stopped or did not answer as the protocol says."""


@dataclass(frozen=True)
class AvrStep:
    sent: bytes  # what the firmware wrote to its UART during the step
    pulse_us: np.ndarray  # the last complete pulse on each servo pin (0: none yet), joint order
    worst_loop_cycles: int
    peak_stack_bytes: int

    def joint_targets_deg(self) -> np.ndarray:
        """The joint angles the pulses command (a servo with no pulse yet holds 0)."""
        return np.where(self.pulse_us > 0, (self.pulse_us - SERVO_CENTER_US) / US_PER_DEGREE, 0.0)


class AvrSession:
    """``allibot_sim <elf> <free RAM start>`` as a child process."""

    def __init__(self, simulator: Path, elf: Path, free_ram_start: int) -> None:
        self._process = subprocess.Popen(
            [str(simulator), str(elf), hex(free_ram_start)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )

    def step(self, seconds: float, data: bytes = b"") -> AvrStep:
        assert self._process.stdin is not None and self._process.stdout is not None
        self._process.stdin.write(f"step {round(seconds * 1e6)} {data.hex() or '-'}\n")
        self._process.stdin.flush()
        line = self._process.stdout.readline().split()
        if len(line) != 15:
            self._process.kill()
            raise AvrError(f"the simulator stopped or said something else: {' '.join(line)[:200]!r}")
        sent = b"" if line[0] == "-" else bytes.fromhex(line[0])
        pulses = np.array([int(v) for v in line[1:13]], float) * 1e6 / F_CPU
        return AvrStep(sent, pulses, int(line[13]), int(line[14]))

    def close(self) -> None:
        if self._process.poll() is None:
            self._process.stdin.close()
            self._process.wait(timeout=5)

    def __enter__(self) -> AvrSession:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# A trot near the middle of the search space, steering with every gain in use.
MEASURED_GAIT = {
    "A_H": 30.0,
    "A_K": 30.0,
    "A_B": 20.0,
    "T": 2.0,
    "phase_lag": 0.25,
    "body_phase": 0.0,
    "kp_body": 1.0,
    "kd_body": 0.2,
    "kp_leg": 0.5,
    "kd_leg": 0.1,
    "saturation_slope": 0.1,
    "body_margin": 20.0,
    "leg_margin": 15.0,
}


def measure_on_avr(avr: AvrSession, control_period_s: float, run_s: float = 2.0) -> tuple[int, int]:
    """HELLO, SET_GAIT, START, then an error angle every control period (the host's rate)
    for ``run_s``; returns (worst loop in cycles, peak stack in bytes). Raises ``AvrError``
    if the firmware does not answer each request."""
    decoder = Decoder()
    avr.step(0.1)  # boot: bytes before Serial.begin are lost, as on the board
    for message in (
        Message(Type.HELLO, 1),
        set_gait(2, Gait.TROT, MEASURED_GAIT),
        Message(Type.START, 3),
    ):
        replies = decoder.feed(avr.step(control_period_s, message.encode()).sent)
        replies += decoder.feed(avr.step(control_period_s).sent)  # a frame takes ~2 ms on the wire
        if not any(r.seq == message.seq and r.type in (Type.ACK, Type.VERSION) for r in replies):
            raise AvrError(f"the firmware did not answer {message.type.name}: {replies}")
    last = None
    for tick in range(round(run_s / control_period_s)):
        error = 0.5 * math.sin(tick * control_period_s)  # rad, swinging both ways
        stamp_ms = round(1000 * tick * control_period_s)
        last = avr.step(control_period_s, Message(Type.ERROR_ANGLE, (4 + tick) % 256, (error, stamp_ms)).encode())
    assert last is not None
    return last.worst_loop_cycles, last.peak_stack_bytes
