"""The firmware's protocol code, compiled on the host, reads the Python codec's frames and answers."""

from __future__ import annotations

import random
import subprocess
from pathlib import Path

import pytest

from allibot.hardware.protocol import GAIT_FIELDS, Decoder, Gait, Message, Nack, Type, set_gait
from tests.firmware_build import compile_harness


@pytest.fixture(scope="module")
def echo(tmp_path_factory) -> Path:
    return compile_harness("protocol_echo", tmp_path_factory.mktemp("firmware"))


def test_firmware_acks_every_host_message_and_counts_garbage(echo):
    sent = [
        Message(Type.HELLO, 1),
        set_gait(2, Gait.TROT, {n: 1.5 for n in GAIT_FIELDS}),
        Message(Type.START, 3),
        Message(Type.ERROR_ANGLE, 4, (0.25, 1234)),
        Message(Type.HEARTBEAT, 5),
        Message(Type.STOP, 6),
        Message(Type.ESTOP, 7),
    ]
    rng = random.Random(0)
    garbage = [bytes(rng.randrange(1, 256) for _ in range(rng.randint(1, 30))) + b"\x00" for _ in range(20)]
    stream = b"".join(m.encode() + g for m, g in zip(sent, garbage, strict=False)) + b"".join(garbage[7:])
    replies = Decoder().feed(subprocess.run([str(echo)], input=stream, capture_output=True, check=True).stdout)
    acks, status = replies[:-1], replies[-1]
    assert [(a.type, a.values) for a in acks] == [(Type.ACK, (int(m.type), m.seq)) for m in sent]
    assert status.type is Type.STATUS and status.values[2] == len(garbage)


def test_firmware_refuses_a_frame_of_the_old_protocol_with_a_bad_version_nack(echo):
    old = Message(Type.SET_GAIT, 9, version=1)  # what a version-1 host sends (its body is not read)
    replies = Decoder().feed(
        subprocess.run([str(echo)], input=old.encode(), capture_output=True, check=True).stdout
    )
    assert (replies[0].type, replies[0].values) == (Type.NACK, (int(Type.SET_GAIT), 9, int(Nack.BAD_VERSION)))
