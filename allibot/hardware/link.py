"""The host end of the serial (ZigBee) link: framed messages, acks, reconnects.

pyserial's ``serial_for_url`` opens a device (``/dev/ttyUSB0``), a pseudo-terminal (the
emulator's) or a ``socket://host:port`` bridge alike. A reader thread decodes what
arrives; ``request`` sends a message and waits for its ACK (or NACK), resending on
timeout; a dropped link is reopened, and only when that keeps failing does a call raise
``LinkError``. One host per robot, twice over: the port is opened exclusively (an
advisory ``flock``, pyserial's ``exclusive=True``, released when the process ends), and a
second allibot on a port in use is refused with one line naming it (``PortInUse``); and
every frame names this link's session (random, ``WallClock.session``), which the robot holds to while it hears
from it within its watchdog time, so a robot that another host holds is refused with one
line too (``RobotInUse``, from ``hello``), whatever that host did about the lock. Once the
robot accepted the session the link keeps it alive with a HEARTBEAT whenever it has sent
nothing for ``HEARTBEAT_S``. Timeouts, the status's age and the heartbeat are read on
``clock`` (the emulator's simulated time in emulation).
"""

from __future__ import annotations

import contextlib
import errno
import select
import threading
import time
from collections.abc import Callable
from dataclasses import replace

import serial
import serial.serialposix

from allibot.core.clock import WallClock
from allibot.core.errors import BackendFault
from allibot.hardware.protocol import VERSION, WATCHDOG_S, Decoder, Message, Nack, Type

HEARTBEAT_S = WATCHDOG_S / 5  # on the link's clock: a few may be lost before the robot lets go
# Wall s between two looks at the time since the last frame: well inside every HEARTBEAT_S.
# In lock-step the waits beat (``SharedClock.every_wait``), and this thread only while the
# emulator runs without the host (``moving_on_its_own``).
HEARTBEAT_POLL_S = 0.02
# pyserial's words when select saw bytes that read then did not get: another program
# reading the same port took them (or a device was unplugged).
SHARED_READ = "multiple access on port"
IN_USE = "backend.port: the robot on {port} is in use by another host (one host per robot)"


class LinkError(BackendFault):
    """The link is down and did not come back; the trial fails with this reason."""


class PortInUse(LinkError):
    """Another program holds the port: waiting would not help, so it is refused at once."""


class RobotInUse(LinkError):
    """The robot refused a frame with NACK IN_USE: another host's session holds it."""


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
        self.session = self.clock.session()  # in every frame sent: the robot tells hosts apart by it
        self._sent_at = self.clock.now()  # when the last frame went out, on the link's clock
        self._closed = False
        self._shared = False  # another program has read bytes off this port
        self.status: Message | None = None
        self.status_time = self.clock.now()  # silence counts from the opening, not from time 0
        self.peer_version: int | None = None  # set when the robot's frames are of another protocol
        self.on_message: Callable[[Message], None] | None = None
        self._open()
        self._reader = threading.Thread(target=self._read_loop, name="allibot-serial", daemon=True)
        self._reader.start()
        self._heartbeat = threading.Thread(target=self._heartbeat_loop, name="allibot-heartbeat", daemon=True)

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
                data = self._read_some(port) if port is not None else b""
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                if self._closed:
                    return
                if SHARED_READ in str(exc):
                    # Another program read the bytes first: reopening would only flush what the
                    # port holds for both. A device that is truly gone fails the next write,
                    # which reopens it (the heartbeat writes, at the least).
                    self._shared = True
                    time.sleep(HEARTBEAT_POLL_S)
                    continue
                try:
                    self._reopen()
                except LinkError:
                    time.sleep(0.2)
                continue
            for message in decoder.feed(data):
                self._dispatch(message)
            self.clock.received(len(data))  # after the dispatch: counted bytes are in hand

    def _read_some(self, port: serial.SerialBase) -> bytes:
        """What the port holds, as soon as it holds anything: a reply is dispatched at once.
        Bytes that were there a moment before the read and are gone by it went to another
        program reading this port (a second host)."""
        if not isinstance(port, serial.serialposix.Serial):
            return port.read(port.in_waiting or 1)
        if not select.select([port.fd], [], [], 0.05)[0]:
            return b""
        data = port.read(port.in_waiting or 1)  # a port that hung up raises here
        if not data:
            self._shared = True
        return data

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
        """Fire and forget (error angles at the camera rate), in this link's session; reopens
        a dropped link once."""
        frame = replace(message, session=self.session).encode()
        for attempt in range(2):
            try:
                with self._lock:
                    if self._serial is None:
                        raise serial.SerialException("closed")
                    self.clock.wrote(len(frame))  # before: bytes the robot gets beyond the count are another's
                    self._serial.write(frame)
                self._sent_at = self.clock.now()
                return
            except (serial.SerialException, OSError):
                if attempt == 1:
                    raise LinkError(f"serial link: {self.port} dropped and did not come back") from None
                self._reopen()

    def request(self, message: Message) -> Message:
        """Send and wait for the reply (ACK / NACK, or VERSION for HELLO), resending every
        ``ack_timeout_s``: a radio link that drops out gets ``reconnect_s`` to come back. A
        NACK IN_USE raises ``RobotInUse``, and so does no answer while another program reads
        the port (it took the answers)."""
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
                    reply = self._replies.pop(key, None)
                if reply is not None and reply.type is Type.NACK and reply.values[2] == Nack.IN_USE:
                    raise RobotInUse(IN_USE.format(port=self.port))
                if reply is not None:
                    return reply
                raise LinkError(f"serial link: the robot on {self.port} speaks protocol {self.peer_version}")
        if self._shared and self.status is not None:  # the robot talks, but another program took the answers
            raise RobotInUse(IN_USE.format(port=self.port))
        raise LinkError(f"serial link: no answer to {message.type.name} from {self.port}")

    def hello(self) -> Message:
        """HELLO until the robot answers with its VERSION, which is returned; from then on, if
        it speaks this protocol, the heartbeat keeps this session alive until ``close``. A
        robot held by another host is asked again for two watchdog times on the link's clock,
        so that a host that has just exited or died (it lets the robot go after one) is no
        reason to refuse; a host still alive after that is: ``RobotInUse``."""
        refused_at = None
        while True:
            try:
                reply = self.request(Message(Type.HELLO, self.next_seq()))
            except RobotInUse:
                refused_at = self.clock.now() if refused_at is None else refused_at
                if self.clock.now() - refused_at >= 2 * WATCHDOG_S:
                    raise
                self.clock.sleep(self.ack_timeout_s)
                continue
            if reply.values[0] == VERSION and not self._heartbeat.is_alive():
                if self.clock.lock_step:  # in lock-step, at its waits: the same simulated times every run
                    self.clock.every_wait(self._beat_if_due)
                self._heartbeat.start()
            return reply

    def _heartbeat_loop(self) -> None:
        while not self._closed:
            time.sleep(HEARTBEAT_POLL_S)
            if self.clock.moving_on_its_own():  # in lock-step, only when it runs without this host
                self._beat_if_due()

    def _beat_if_due(self) -> None:
        if not self._closed and self.clock.now() - self._sent_at >= HEARTBEAT_S:
            # seq 0, not the next one: that belongs to the thread that waits for its reply
            with contextlib.suppress(LinkError):  # a dropped link: the reader reopens it
                self.send(Message(Type.HEARTBEAT))

    def close(self) -> None:
        self._closed = True
        with self._lock:
            if self._serial is not None:
                with contextlib.suppress(serial.SerialException, OSError):
                    self._serial.close()
        self._reader.join(timeout=1.0)
        if self._heartbeat.is_alive():
            self._heartbeat.join(timeout=1.0)
