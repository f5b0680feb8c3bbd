"""The firmware sketch's own dispatch, compiled on the host, reads the Python codec's frames and answers."""

from __future__ import annotations

import random
import subprocess
from pathlib import Path

import pytest

from allibot.hardware.protocol import GAIT_FIELDS, Decoder, Gait, Message, Nack, Type, set_gait
from tests.firmware_build import compile_harness


@pytest.fixture(scope="module")
def sketch(tmp_path_factory) -> Path:
    """allibot.ino itself, its dispatch and loop, on host stubs of its Arduino calls (sketch_dispatch.cpp)."""
    return compile_harness("sketch_dispatch", tmp_path_factory.mktemp("firmware"))


def replies_to(sketch: Path, stream: bytes) -> list[Message]:
    return Decoder().feed(subprocess.run([str(sketch)], input=stream, capture_output=True, check=True).stdout)


GAIT = {n: 1.5 for n in GAIT_FIELDS}
VERSION = (Type.VERSION, (3, 3, 12))  # protocol 3, firmware 3, 12 joints (allibot.ino)


def test_firmware_acks_every_host_message_and_counts_garbage(sketch):
    sent = [
        Message(Type.HELLO, 1),
        set_gait(2, Gait.TROT, GAIT),
        Message(Type.START, 3),
        Message(Type.ERROR_ANGLE, 4, (0.25, 1234)),
        Message(Type.HEARTBEAT, 5),
        set_gait(6, Gait.TROT, GAIT),  # while running: refused
        Message(Type.STOP, 7),
        set_gait(8, Gait.TROT, {**GAIT, "T": 0.0}),  # no period: refused
        Message(Type.ESTOP, 9),
    ]
    rng = random.Random(0)
    garbage = [bytes(rng.randrange(1, 256) for _ in range(rng.randint(1, 30))) + b"\x00" for _ in range(20)]
    stream = b"".join(m.encode() + g for m, g in zip(sent, garbage, strict=False)) + b"".join(garbage[len(sent) :])
    replies = replies_to(sketch, stream)
    answers, status = replies[:-1], replies[-1]
    assert [(a.type, a.seq, a.values) for a in answers] == [
        (VERSION[0], 1, VERSION[1]),  # HELLO: the version, not an ack
        (Type.ACK, 2, (int(Type.SET_GAIT), 2)),
        (Type.ACK, 3, (int(Type.START), 3)),
        # ERROR_ANGLE (seq 4): at the control rate, never acked
        (Type.ACK, 5, (int(Type.HEARTBEAT), 5)),
        (Type.NACK, 6, (int(Type.SET_GAIT), 6, int(Nack.BAD_STATE))),
        (Type.ACK, 7, (int(Type.STOP), 7)),
        (Type.NACK, 8, (int(Type.SET_GAIT), 8, int(Nack.BAD_PARAMS))),
        (Type.ACK, 9, (int(Type.ESTOP), 9)),
    ]
    assert status.type is Type.STATUS and status.values[2] == len(garbage)  # the harness's count of the reader's


def test_firmware_refuses_a_frame_of_the_old_protocol_with_a_bad_version_nack(sketch):
    old = [Message(Type.SET_GAIT, 9, version=1), Message(Type.HELLO, 10, version=1)]  # a version-1 host's
    replies = replies_to(sketch, b"".join(m.encode() for m in old))
    assert (replies[0].type, replies[0].values) == (Type.NACK, (int(Type.SET_GAIT), 9, int(Nack.BAD_VERSION)))
    assert (replies[1].type, replies[1].seq, replies[1].values) == (VERSION[0], 10, VERSION[1])  # HELLO: answered


def test_firmware_refuses_another_sessions_frames_while_its_host_is_alive(sketch):
    """millis() stays at 0 in the harness: the first session's host never falls silent."""
    first, second = 0x0BADCAFE, 0x5EC0DD
    sent = [
        Message(Type.HELLO, 1, session=first),
        Message(Type.HELLO, 2, session=second),  # another host: in use
        Message(Type.START, 3, session=second),  # nor does it drive the robot without a HELLO
        Message(Type.START, 4, session=first),
        Message(Type.HELLO, 5, session=first),  # the same host again (a resent HELLO): answered
    ]
    replies = replies_to(sketch, b"".join(m.encode() for m in sent))[:-1]
    assert [(r.type, r.seq, r.values) for r in replies] == [
        (VERSION[0], 1, VERSION[1]),
        (Type.NACK, 2, (int(Type.HELLO), 2, int(Nack.IN_USE))),
        (Type.NACK, 3, (int(Type.START), 3, int(Nack.IN_USE))),
        (Type.ACK, 4, (int(Type.START), 4)),
        (VERSION[0], 5, VERSION[1]),
    ]
