"""The emulated robot's firmware, in either of two forms held to the same tests.

``MirrorFirmware`` is allibot.ino's logic in Python, for machines without the AVR
toolchain: it speaks the protocol, runs the gait on board with the PD steering the host
sent (the Python gaits and guidance, which the parity tests hold equal to the
firmware's), enforces the joint limits, goes to the safe pose when its watchdog fires,
and refuses another host's frames while its session's host is alive. ``AvrFirmware`` is
the built ``allibot.elf`` itself on a simulated ATmega328P
(``allibot.hardware.avr_session``): the host's bytes go into its UART, its servo pulse
widths are the joint set-points.

Both advance only when ``tick`` is called, by the control period of simulated time, so
the firmware and the simulated body keep one clock whatever the machine's load.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from allibot.control.guidance import PDSteering
from allibot.gait import SteeringOffsets
from allibot.gait.anguilliform import AnguilliformGait
from allibot.gait.trot import TrotGait
from allibot.hardware.avr_session import AvrSession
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

FIRMWARE_VERSION = 3  # allibot.ino's kFirmwareVersion
JOINTS = 12
STATUS_DT = 0.1  # allibot.ino's kStatusPeriodMs
BOOT_S = 0.1  # the AVR's setup() before its UART listens
ANSWER_STEP_S, ANSWER_MAX_S = 0.005, 0.05  # the AVR answering another host off the lock-step clock


class Firmware(Protocol):
    state: State
    targets: np.ndarray  # joint set-points, deg, joint order

    def receive(self, data: bytes) -> bytes:
        """Bytes from the host; returns what the robot answers at once."""

    def tick(self, dt: float) -> bytes:
        """Advance ``dt`` s of simulated time; returns what the robot sent meanwhile."""

    def answer(self) -> bytes:
        """What the robot answers, off the lock-step clock, to what ``receive`` got since the
        last tick: another host's frames, which the robot must answer while its host thinks."""


class MirrorFirmware:
    """allibot.ino in Python (one ``handle`` per frame, one ``tick`` per control period)."""

    def __init__(self, watchdog_s: float, joint_limits_deg: np.ndarray) -> None:
        self.watchdog_s, self.limits = watchdog_s, joint_limits_deg
        self.decoder = Decoder()
        self.gaits = {Gait.TROT: TrotGait(), Gait.ANGUILLIFORM: AnguilliformGait()}
        self.state, self.gait_id, self.params = State.IDLE, Gait.TROT, {}
        self.steering: PDSteering | None = None
        self.offsets, self.last_stamp_ms = SteeringOffsets(), None
        self.now = self.started = self.last_rx = self.last_status = 0.0
        self.watchdog_trips = 0
        self.targets = np.zeros(JOINTS)
        self.session: int | None = None  # the session that holds the robot while last_rx is recent

    def receive(self, data: bytes) -> bytes:
        return b"".join(reply.encode() for m in self.decoder.feed(data) if (reply := self.handle(m)) is not None)

    def handle(self, m: Message) -> Message | None:
        version = Message(Type.VERSION, m.seq, (VERSION, FIRMWARE_VERSION, JOINTS))
        if m.version != VERSION:  # a HELLO of any version: the host learns which protocol this robot speaks
            return version if m.type is Type.HELLO else self.nack(m, Nack.BAD_VERSION)
        # As the firmware: another host's frame while the session's host is alive is refused and
        # feeds neither the watchdog nor the session; any frame binds a free robot.
        if self.session not in (None, m.session) and self.now - self.last_rx <= self.watchdog_s:
            return self.nack(m, Nack.IN_USE)
        self.session, self.last_rx = m.session, self.now
        if m.type is Type.HELLO:
            return version
        ack = Message(Type.ACK, m.seq, (int(m.type), m.seq))
        if m.type is Type.SET_GAIT:
            if self.state is State.RUNNING:
                return self.nack(m, Nack.BAD_STATE)
            self.gait_id, self.params = gait_params(m)
            self.steering = PDSteering(**{name: self.params[name] for name in STEERING_FIELDS})
            return ack
        if m.type is Type.START:
            self.state, self.started = State.RUNNING, self.now
            self.offsets, self.last_stamp_ms = SteeringOffsets(), None
            if self.steering is not None:
                self.steering.reset()
            return ack
        if m.type in (Type.STOP, Type.ESTOP):
            self.state = State.STOPPED if m.type is Type.STOP else State.ESTOPPED
            self.targets = np.zeros(JOINTS)
            return ack
        if m.type is Type.HEARTBEAT:
            return ack
        if m.type is Type.ERROR_ANGLE and self.steering is not None:
            error, stamp_ms = m.values
            # The rate's dt from the camera's timestamps, as the firmware takes it.
            dt = 0.0 if self.last_stamp_ms is None else (stamp_ms - self.last_stamp_ms) / 1000.0
            self.last_stamp_ms = stamp_ms
            self.offsets = self.steering.update(error, dt)
        return None

    def answer(self) -> bytes:
        return b""  # answered in ``receive``

    @staticmethod
    def nack(m: Message, reason: Nack) -> Message:
        return Message(Type.NACK, m.seq, (int(m.type), m.seq, int(reason)))

    def tick(self, dt: float) -> bytes:
        self.now += dt
        if self.state is State.RUNNING and self.now - self.last_rx > self.watchdog_s:
            self.state, self.targets = State.WATCHDOG, np.zeros(JOINTS)
            self.watchdog_trips += 1
        if self.state is State.RUNNING:
            steer = self.offsets
            if self.gait_id is Gait.ANGUILLIFORM:
                steer = SteeringOffsets(body=steer.body)
            gait = self.gaits[self.gait_id].targets(self.now - self.started, self.params, steer)
            self.targets = np.clip(gait.as_degrees(), -self.limits, self.limits)
        if self.now - self.last_status < STATUS_DT - 1e-9:
            return b""
        self.last_status = self.now
        t = self.now - self.started if self.state is State.RUNNING else 0.0
        joints = [int(round(v * 100)) for v in self.targets]
        return Message(Type.STATUS, 0, (int(self.state), t, self.watchdog_trips % 256, *joints)).encode()


class AvrFirmware:
    """The built firmware in simavr: what the host sent goes into its UART at the next tick."""

    def __init__(self, session: AvrSession) -> None:
        self.session = session
        self.decoder = Decoder()
        self.state = State.IDLE
        self.targets = np.zeros(JOINTS)
        self._pending = bytearray()
        session.step(BOOT_S)

    def receive(self, data: bytes) -> bytes:
        self._pending += data
        return b""

    def answer(self) -> bytes:
        """The AVR runs ``ANSWER_STEP_S`` at a time until its reply is out (``ANSWER_MAX_S`` at
        most): its clock gets ahead of the body's by that, the host that holds it ages as little."""
        replies, sent = Decoder(), b""
        for _ in range(round(ANSWER_MAX_S / ANSWER_STEP_S)):
            out = self.tick(ANSWER_STEP_S)
            sent += out
            if any(m.answers() is not None for m in replies.feed(out)):
                break
        return sent

    def tick(self, dt: float) -> bytes:
        step = self.session.step(dt, bytes(self._pending))
        self._pending.clear()
        for message in self.decoder.feed(step.sent):
            if message.type is Type.STATUS and message.version == VERSION:
                self.state = State(message.values[0])
        self.targets = step.joint_targets_deg()
        return step.sent
