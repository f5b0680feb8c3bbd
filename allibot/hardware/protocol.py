"""Binary protocol between the host and the Alli-bot's Arduino over the ZigBee serial link.

A frame is COBS-encoded (``cobs`` package) and ends with one 0x00 byte; decoded, it is

    version (u8) | type (u8) | seq (u8) | [session (u32)] | body (type-specific, little-endian) | CRC-16 (u16)

with CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over everything before it; a host's
frame (types below 0x80) names the host's session, the robot's frames do not. See
docs/protocol.md. The decoder never raises on bad bytes: a frame that fails COBS, the
CRC, the type or its length is counted and dropped. A frame of another protocol version
comes out with its ``version`` (and, but for VERSION, no values): each end refuses it
with a clear message instead of losing it in silence.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass, field
from enum import IntEnum

from cobs import cobs

VERSION = 3  # 3: a host's frames name its session; 2: SET_GAIT carries the PD rates and the saturation slope
DELIMITER = b"\x00"
MAX_FRAME = 96  # bytes before COBS; longer runs of non-zero bytes are garbage
# allibot.ino's kWatchdogMs: a robot that hears nothing from its session's host for this
# long stops its servos and is free for another host.
WATCHDOG_S = 0.5


class Type(IntEnum):
    HELLO = 0x01  # host → robot: who are you? (answered whatever its version)
    SET_GAIT = 0x02  # gait id + parameters + steering gains
    START = 0x03
    STOP = 0x04  # finish the run, servos to the rest pose
    ESTOP = 0x05  # immediately to the safe pose; needs a new START
    HEARTBEAT = 0x06
    ERROR_ANGLE = 0x07  # line-of-sight error (rad) at the camera rate
    ACK = 0x80  # robot → host
    VERSION = 0x81
    NACK = 0x82
    STATUS = 0x83


class Gait(IntEnum):
    TROT = 0
    ANGUILLIFORM = 1


class State(IntEnum):
    IDLE = 0
    RUNNING = 1
    STOPPED = 2
    ESTOPPED = 3
    WATCHDOG = 4  # stopped by the watchdog: nothing arrived in time


class Nack(IntEnum):
    BAD_STATE = 1
    BAD_PARAMS = 2
    UNKNOWN = 3
    BAD_VERSION = 4  # the frame's protocol version is not the robot's
    IN_USE = 5  # the frame's session is not the one that holds the robot: in use by another host


GAIT_PARAMETERS = ("A_H", "A_K", "A_B", "T", "phase_lag", "body_phase", "tuck_hip", "tuck_knee")
# The PD steering the robot runs on board (guidance.PDSteering's fields, in the firmware's order).
STEERING_FIELDS = ("kp_body", "kd_body", "kp_leg", "kd_leg", "saturation_slope", "body_margin", "leg_margin")
GAIT_FIELDS = GAIT_PARAMETERS + STEERING_FIELDS  # SET_GAIT's floats
BODIES = {
    Type.HELLO: "",
    Type.SET_GAIT: "<B" + "f" * len(GAIT_FIELDS),
    Type.START: "",
    Type.STOP: "",
    Type.ESTOP: "",
    Type.HEARTBEAT: "",
    Type.ERROR_ANGLE: "<fI",  # error (rad), camera timestamp (ms)
    Type.ACK: "<BB",  # acknowledged type, its seq
    Type.VERSION: "<BHB",  # protocol version, firmware version, joints
    Type.NACK: "<BBB",  # refused type, its seq, reason
    Type.STATUS: "<BfB" + "h" * 12,  # state, gait time (s), watchdog trips, joint targets (centi-degrees)
}


def from_host(kind: Type) -> bool:
    """A host's frame (types below 0x80): its header names the host's session after the seq."""
    return kind < 0x80


def header(kind: Type) -> str:
    """The struct layout before the body: version, type, seq, and a host's frame's session."""
    return "<BBBI" if from_host(kind) else "<BBB"


@dataclass(frozen=True)
class Message:
    type: Type
    seq: int = 0
    values: tuple = field(default_factory=tuple)
    version: int = VERSION
    session: int = 0  # a host's frame: its host's session (u32); not sent in a robot's

    def answers(self) -> Type | None:
        """The type of the request this reply answers (an ACK or NACK names it, a VERSION
        answers HELLO); None for a frame that answers nothing."""
        if self.type is Type.VERSION:
            return Type.HELLO
        if self.type not in (Type.ACK, Type.NACK):
            return None
        try:
            return Type(self.values[0])
        except ValueError:  # a type this protocol does not know
            return None

    def encode(self) -> bytes:
        head = (self.version, int(self.type), self.seq & 0xFF) + ((self.session,) if from_host(self.type) else ())
        payload = struct.pack(header(self.type), *head)
        payload += struct.pack(BODIES[self.type], *self.values) if self.values else b""
        payload += struct.pack("<H", crc16(payload))
        return cobs.encode(payload) + DELIMITER


def crc16(data: bytes) -> int:
    return binascii.crc_hqx(data, 0xFFFF)


def set_gait(seq: int, gait: Gait, params: dict[str, float]) -> Message:
    return Message(Type.SET_GAIT, seq, (int(gait), *(float(params.get(n, 0.0)) for n in GAIT_FIELDS)))


def gait_params(message: Message) -> tuple[Gait, dict[str, float]]:
    return Gait(message.values[0]), dict(zip(GAIT_FIELDS, message.values[1:], strict=True))


class Decoder:
    """Feed bytes as they arrive; complete, valid messages come out. Never raises."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.rejected = 0

    def feed(self, data: bytes) -> list[Message]:
        out = []
        self._buffer.extend(data)
        while True:
            end = self._buffer.find(0)
            if end < 0:
                if len(self._buffer) > 2 * MAX_FRAME:  # no delimiter in sight: noise
                    self._buffer.clear()
                    self.rejected += 1
                break
            frame = bytes(self._buffer[:end])
            del self._buffer[: end + 1]
            if frame:
                message = self._parse(frame)
                if message is None:
                    self.rejected += 1
                else:
                    out.append(message)
        return out

    @staticmethod
    def _parse(frame: bytes) -> Message | None:
        try:
            payload = cobs.decode(frame)
        except cobs.DecodeError:
            return None
        if len(payload) < 5 or len(payload) > MAX_FRAME:
            return None
        body, (crc,) = payload[:-2], struct.unpack("<H", payload[-2:])
        if crc16(body) != crc:
            return None
        try:
            kind = Type(body[1])
        except ValueError:
            return None
        if body[0] != VERSION and kind is not Type.VERSION:  # only VERSION keeps its layout in every version
            return Message(kind, body[2], (), version=body[0])
        head = struct.calcsize(header(kind))
        layout, data = BODIES[kind], body[head:]
        if len(body) < head or len(data) != (struct.calcsize(layout) if layout else 0):
            return None
        session = struct.unpack_from("<I", body, 3)[0] if from_host(kind) else 0
        values = struct.unpack(layout, data) if layout else ()
        return Message(kind, body[2], values, version=body[0], session=session)
