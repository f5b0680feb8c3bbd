"""The built firmware in simavr and its Python mirror, fed the same frames: both steer with every PD gain,
and both obey one host at a time."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from allibot.emulator.firmware import AvrFirmware, Firmware, MirrorFirmware
from allibot.hardware.avr_session import MEASURED_GAIT, AvrSession
from allibot.hardware.protocol import WATCHDOG_S, Decoder, Gait, Message, Nack, State, Type, set_gait
from tests.firmware_build import build_avr_firmware

DT = 0.02
LIMITS = np.array([40.0] * 4 + [45.0] * 8)  # allibot.ino's kLimits


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return build_avr_firmware(tmp_path_factory.mktemp("avr"))


def body_joints_while_steering(firmware: Firmware, kd_body: float, seconds: float = 1.5) -> np.ndarray:
    """SET_GAIT (anguilliform, the body steers), START, then an error angle each control
    period swinging both ways; the body joints' set-points (deg) at each period."""
    firmware.tick(DT)
    gait = {**MEASURED_GAIT, "kd_body": kd_body}
    for message in (set_gait(1, Gait.ANGUILLIFORM, gait), Message(Type.START, 2)):
        firmware.receive(message.encode())
        firmware.tick(DT)
        firmware.tick(DT)
    body = []
    for tick in range(round(seconds / DT)):
        error = 0.5 * math.sin(2.0 * tick * DT)
        firmware.receive(Message(Type.ERROR_ANGLE, 3 + tick, (error, round(1000 * tick * DT))).encode())
        firmware.tick(DT)
        body.append(firmware.targets[:4].copy())
    assert firmware.state is State.RUNNING
    return np.array(body)


def avr(built) -> AvrFirmware:
    return AvrFirmware(AvrSession(built.simulator, built.elf, built.sizes.free_ram_start))


def test_kd_body_changes_the_steering_on_the_avr_firmware_and_on_the_mirror_alike(built):
    without, with_kd = (body_joints_while_steering(avr(built), kd) for kd in (0.0, 0.2))
    mirror_without, mirror_with_kd = (
        body_joints_while_steering(MirrorFirmware(0.5, LIMITS), kd) for kd in (0.0, 0.2)
    )
    # The offset the rate term adds to every body joint (deg), period by period.
    change, mirror_change = (with_kd - without).mean(axis=1), (mirror_with_kd - mirror_without).mean(axis=1)
    assert np.max(np.abs(change)) > 5.0 and np.max(np.abs(mirror_change)) > 5.0
    # The same on both, the AVR a control period later: its UART takes the frame while the
    # period runs, the mirror at once.
    assert np.max(np.abs(change[2:] - mirror_change[1:-1])) < 0.5


def answers(firmware: Firmware, message: Message) -> list[tuple[Type, tuple]]:
    """What the robot answers ``message`` with (its STATUS frames aside), over two control
    periods: the AVR's UART takes the frame during the first."""
    sent = firmware.receive(message.encode()) + firmware.tick(DT) + firmware.tick(DT)
    return [(m.type, m.values) for m in Decoder().feed(sent) if m.type is not Type.STATUS]


@pytest.mark.parametrize("kind", ["avr", "mirror"])
def test_a_second_host_is_refused_while_the_first_is_alive_and_let_in_after_it_falls_silent(built, kind):
    firmware = avr(built) if kind == "avr" else MirrorFirmware(WATCHDOG_S, LIMITS)
    first, second = 0x1234, 0xABCDEF01
    version = (Type.VERSION, (3, 3, 12))
    assert answers(firmware, Message(Type.HELLO, 1, session=first)) == [version]
    for message in (set_gait(2, Gait.TROT, MEASURED_GAIT), Message(Type.START, 2)):
        assert answers(firmware, replace(message, session=first)) == [(Type.ACK, (int(message.type), 2))]
    in_use = (Type.NACK, (int(Type.HELLO), 3, int(Nack.IN_USE)))
    assert answers(firmware, Message(Type.HELLO, 3, session=second)) == [in_use]
    # The first host falls silent; the second keeps asking, at every period, and is refused
    # until the first's watchdog time has passed: its frames feed neither the watchdog nor the session.
    replies = []
    for _ in range(round(2 * WATCHDOG_S / DT)):
        replies += answers(firmware, Message(Type.HEARTBEAT, 4, session=second))
    assert replies[0] == (Type.NACK, (int(Type.HEARTBEAT), 4, int(Nack.IN_USE)))
    assert replies[-1] == (Type.ACK, (int(Type.HEARTBEAT), 4))  # the robot is the second host's now
    assert firmware.state is State.WATCHDOG  # the first host's run stopped: nobody else fed it
    assert answers(firmware, Message(Type.HELLO, 5, session=first)) == [
        (Type.NACK, (int(Type.HELLO), 5, int(Nack.IN_USE)))
    ]
