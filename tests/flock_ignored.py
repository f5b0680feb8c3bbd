"""``python -m allibot`` as a program that ignores the port's lock: only the robot can refuse it.

    python tests/flock_ignored.py -- <allibot arguments>

The serial link asks pyserial for the port alone (an advisory ``flock``); here pyserial
opens it without asking, as any program may, so a test sees what the robot itself does
about a second host (docs/hardware.md, "One host per robot").
"""

from __future__ import annotations

import sys

import serial

_open = serial.serial_for_url


def open_without_the_lock(url: str, *args, exclusive: bool | None = None, **kwargs) -> serial.SerialBase:
    """pyserial's ``serial_for_url``, with the lock never asked for."""
    return _open(url, *args, **kwargs)


if __name__ == "__main__":
    sep, *allibot_args = sys.argv[1:]
    assert sep == "--", sys.argv
    serial.serial_for_url = open_without_the_lock
    from allibot.cli.app import main

    sys.argv = ["allibot", *allibot_args]
    main()
