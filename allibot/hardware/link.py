"""The host end of the serial (ZigBee) link: framed messages, acks, reconnects.

pyserial's ``serial_for_url`` opens a device (``/dev/ttyUSB0``), a pseudo-terminal (the
emulator's) or a ``socket://host:port`` bridge alike. A reader thread decodes what
arrives; ``request`` sends a message and waits for its ACK (or NACK), resending on
timeout; a dropped link is reopened, and only when that keeps failing does a call raise
``LinkError``. The port is opened exclusively (an advisory ``flock``, pyserial's
``exclusive=True``, released when the process ends): one host per robot, and a second
allibot on a port in use is refused with one line naming it (``PortInUse``). Timeouts
and the status's age are read on ``clock`` (the emulator's simulated time in emulation).
"""

from __future__ import annotations

import contextlib
import errno
import threading
import time
from collections.abc import Callable

import serial

from allibot.core.clock import WallClock
from allibot.core.errors import BackendFault
from allibot.hardware.protocol import VERSION, Decoder, Message, Type


class LinkError(BackendFault):
    """The link is down and did not come back; the trial fails with this reason."""


class PortInUse(LinkError):
    """Another program holds the port: waiting would not help, so it is refused at once."""


class SerialLink:
    def __init__(
        self,
        port: str,
        baudrate: int = 57600,
        ack_timeout_s: float = 0.3,
        retries: int = 3,
        reconnect_s: float = 3.0,
        clock: WallClock | None = None,
    ) -> None:
        self.port, self.baudrate = port, baudrate
        self.clock = clock or WallClock()
        self.ack_timeout_s, self.retries, self.reconnect_s = ack_timeout_s, retries, reconnect_s
        self._serial: serial.SerialBase | None = None
        self._lock = threading.Lock()
        self._replies: dict[tuple[int, int], Message] = {}
        self._replies_lock = threading.Lock()
        self._seq = 0
        self._closed = False
        self.status: Message | None = None
        self.status_time = 0.0
        self.peer_version: int | None = None  # set when the robot's frames are of another protocol
        self.on_message: Callable[[Message], None] | None = None
        self._open()
        self._reader = threading.Thread(target=self._read_loop, name="allibot-serial", daemon=True)
        self._reader.start()

    # ----------------------------------------------------------------------------------
    def _open(self) -> None:
        deadline = time.monotonic() + self.reconnect_s  # opening a device: wall-clock time
        while True:
            try:
                self._serial = serial.serial_for_url(
                    self.port, baudrate=self.baudrate, timeout=0.05, write_timeout=0.5, exclusive=True
                )
                return
            except (serial.SerialException, OSError) as exc:
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):  # the lock is another program's
                    raise PortInUse(
                        f"backend.port: {self.port} is in use by another program (one host per robot)"
                    ) from None
                if time.monotonic() > deadline:
                    raise LinkError(f"backend.port: cannot open '{self.port}' ({exc})") from None
                time.sleep(0.2)

    def _reopen(self) -> None:
        with self._lock:
            try:
                if self._serial is not None:
                    self._serial.close()
            except (serial.SerialException, OSError):
                pass
            self._serial = None
            self._open()

    def _read_loop(self) -> None:
        decoder = Decoder()
        while not self._closed:
            try:
                port = self._serial
                data = port.read(256) if port is not None else b""
            except (serial.SerialException, OSError, TypeError, AttributeError):
                if self._closed:
                    return
                try:
                    self._reopen()
                except LinkError:
                    time.sleep(0.2)
                continue
            for message in decoder.feed(data):
                self._dispatch(message)

    def _dispatch(self, message: Message) -> None:
        if message.version != VERSION:
            self.peer_version = message.version
            if message.type is not Type.VERSION:  # its layout may differ: only the answer to HELLO is read
                return
        if message.type is Type.STATUS:
            self.status, self.status_time = message, self.clock.now()
        elif message.type in (Type.ACK, Type.NACK):
            with self._replies_lock:
                self._replies[(message.values[0], message.values[1])] = message
        elif message.type is Type.VERSION:
            with self._replies_lock:
                self._replies[(int(Type.HELLO), message.seq)] = message
        if self.on_message is not None:
            self.on_message(message)

    # ----------------------------------------------------------------------------------
    def next_seq(self) -> int:
        self._seq = (self._seq + 1) % 256
        return self._seq

    def send(self, message: Message) -> None:
        """Fire and forget (error angles at the camera rate); reopens a dropped link once."""
        frame = message.encode()
        for attempt in range(2):
            try:
                with self._lock:
                    if self._serial is None:
                        raise serial.SerialException("closed")
                    self._serial.write(frame)
                return
            except (serial.SerialException, OSError):
                if attempt == 1:
                    raise LinkError(f"serial link: {self.port} dropped and did not come back") from None
                self._reopen()

    def request(self, message: Message) -> Message:
        """Send and wait for the reply (ACK / NACK, or VERSION for HELLO), resending every
        ``ack_timeout_s``: a radio link that drops out gets ``reconnect_s`` to come back."""
        key = (int(message.type), message.seq)
        deadline = self.clock.now() + max(self.reconnect_s, self.retries * self.ack_timeout_s)
        while self.clock.now() < deadline:
            self.send(message)
            # A robot of another protocol never answers this one: no use waiting for it.
            answered = self.clock.wait_until(
                lambda: key in self._replies or self.peer_version is not None, self.ack_timeout_s
            )
            if answered:
                with self._replies_lock:
                    if key in self._replies:
                        return self._replies.pop(key)
                raise LinkError(f"serial link: the robot on {self.port} speaks protocol {self.peer_version}")
        raise LinkError(f"serial link: no answer to {message.type.name} from {self.port}")

    def close(self) -> None:
        self._closed = True
        with self._lock:
            if self._serial is not None:
                with contextlib.suppress(serial.SerialException, OSError):
                    self._serial.close()
        self._reader.join(timeout=1.0)
