"""The serial protocol: every message round-trips; garbage, truncation and corruption never crash."""

from __future__ import annotations

import random

import pytest
from cobs import cobs

from allibot.hardware.protocol import (
    BODIES,
    GAIT_FIELDS,
    VERSION,
    Decoder,
    Gait,
    Message,
    Type,
    from_host,
    gait_params,
    set_gait,
)


def sample(kind: Type) -> Message:
    rng = random.Random(int(kind))
    values = []
    for code in BODIES[kind].lstrip("<"):
        values.append(
            {
                "B": rng.randrange(256),
                "H": rng.randrange(65536),
                "I": rng.randrange(2**32),
                "h": rng.randrange(-32768, 32768),
                "f": float(rng.randint(-1000, 1000)) / 8,
            }[code]
        )
    session = rng.randrange(2**32) if from_host(kind) else 0  # only a host's frame names its session
    return Message(kind, rng.randrange(256), tuple(values), session=session)


@pytest.mark.parametrize("kind", list(Type))
def test_every_message_round_trips(kind):
    message = sample(kind)
    frame = message.encode()
    assert frame.endswith(b"\x00") and b"\x00" not in frame[:-1]
    assert Decoder().feed(frame) == [message]


def test_a_host_frame_names_its_session_after_the_seq_and_a_robot_frame_does_not():
    hello = Message(Type.HELLO, 7, session=0x12345678).encode()
    ack = Message(Type.ACK, 7, (int(Type.HELLO), 7)).encode()
    assert cobs.decode(hello[:-1])[:7] == bytes([VERSION, Type.HELLO, 7, 0x78, 0x56, 0x34, 0x12])
    assert cobs.decode(ack[:-1])[:5] == bytes([VERSION, Type.ACK, 7, Type.HELLO, 7])


def test_a_reply_names_the_request_it_answers_and_no_other_frame_answers_anything():
    assert Message(Type.ACK, 9, (int(Type.START), 9)).answers() is Type.START
    assert Message(Type.NACK, 9, (int(Type.HEARTBEAT), 9, 1)).answers() is Type.HEARTBEAT
    assert Message(Type.VERSION, 9, (VERSION, 3, 12)).answers() is Type.HELLO
    assert Message(Type.ACK, 9, (0x7F, 9)).answers() is None  # a type of no protocol
    assert all(sample(kind).answers() is None for kind in Type if kind not in (Type.ACK, Type.NACK, Type.VERSION))


def test_gait_parameters_round_trip():
    params = {name: float(i) + 0.5 for i, name in enumerate(GAIT_FIELDS)}
    gait, decoded = gait_params(Decoder().feed(set_gait(7, Gait.ANGUILLIFORM, params).encode())[0])
    assert gait is Gait.ANGUILLIFORM and decoded == params


def test_a_stream_split_anywhere_yields_the_same_messages():
    messages = [sample(kind) for kind in Type] * 3
    stream = b"".join(m.encode() for m in messages)
    rng = random.Random(1)
    decoder, out, i = Decoder(), [], 0
    while i < len(stream):
        step = rng.randint(1, 7)
        out += decoder.feed(stream[i : i + step])
        i += step
    assert out == messages and decoder.rejected == 0


def test_random_bytes_never_crash_and_yield_nothing_valid_by_chance():
    rng = random.Random(2)
    decoder = Decoder()
    accepted = 0
    for _ in range(2000):
        accepted += len(decoder.feed(bytes(rng.randrange(256) for _ in range(rng.randint(0, 60)))))
    assert accepted <= 2  # a 16-bit CRC plus version, type and length checks
    assert decoder.rejected > 100


def test_truncated_and_corrupted_frames_are_rejected_and_the_stream_recovers():
    rng = random.Random(3)
    good = sample(Type.STATUS)
    frame = good.encode()
    for _ in range(500):
        decoder = Decoder()
        broken = bytearray(frame)
        if rng.random() < 0.5:
            broken = broken[: rng.randrange(1, len(frame) - 1)] + b"\x00"  # truncated
        else:
            k = rng.randrange(len(frame) - 1)
            broken[k] = (broken[k] + rng.randrange(1, 255)) % 256 or 1  # corrupted, no new delimiter
        assert decoder.feed(bytes(broken)) == []
        assert decoder.rejected >= 1
        assert decoder.feed(frame) == [good]  # the next good frame is read


def test_an_endless_run_without_delimiter_is_dropped():
    decoder = Decoder()
    assert decoder.feed(b"\x01" * 1000) == []
    assert decoder.rejected == 1
    assert decoder.feed(sample(Type.ACK).encode()) == [sample(Type.ACK)]


def test_a_frame_of_another_protocol_version_comes_out_marked_and_only_version_is_read():
    status, version = sample(Type.STATUS), sample(Type.VERSION)
    old_status = Message(Type.STATUS, status.seq, status.values, version=VERSION - 1)
    old_version = Message(Type.VERSION, version.seq, version.values, version=VERSION - 1)
    decoded = Decoder().feed(old_status.encode() + old_version.encode())
    assert decoded == [Message(Type.STATUS, status.seq, (), version=VERSION - 1), old_version]
