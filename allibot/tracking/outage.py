"""Tracking outages during an optimization: the run goes on, says so once, and MLflow catches up.

``result.json`` is the record and MLflow its mirror, so a tracking call that fails (the
server died, the network went, the database behind it stopped) must not stop a run on
the robot. The first failure starts an outage: one line says so, and the calls after it
are skipped. Every few seconds a call probes the server; once it answers, ``catch_up``
(the record mirrored again, ``RecordMirror.sync``) runs before the call, and a call the
catch-up made redundant (closing a run the record already holds) is skipped.
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable, Iterator
from typing import TypeVar

from allibot.core.errors import describe
from allibot.tracking.store import unreachable

T = TypeVar("T")
RETRY_INTERVAL_S = 5.0  # between probes of a lost server
PROBE_TIMEOUT_S = 2.0
log = logging.getLogger(__name__)


class OutageGuard:
    """Runs tracking calls; with ``notify`` set, a failed call starts an outage instead of raising."""

    def __init__(self, uri: str, notify: Callable[[str], None] | None = None, hint: str = "") -> None:
        self.uri, self.notify, self.hint = uri, notify, hint
        self.catch_up: Callable[[], str] | None = None  # mirrors the record; returns what it did
        self.down_since: float | None = None
        self._next_probe = 0.0
        self._strict = notify is None

    @property
    def down(self) -> bool:
        return self.down_since is not None

    @contextlib.contextmanager
    def strict(self) -> Iterator[None]:
        """Calls raise inside (a catch-up or a sync is all or nothing, and idempotent)."""
        was, self._strict = self._strict, True
        try:
            yield
        finally:
            self._strict = was

    def attempt(self, call: Callable[[], T], redundant_after_catch_up: bool, last_chance: bool) -> T | None:
        """``call()``, or None while the server is lost. ``last_chance``: probe now, whatever the interval
        (the run is ending)."""
        if self._strict:
            return call()
        if self.down and (not self._recovered(last_chance) or redundant_after_catch_up):
            return None
        try:
            return call()
        except Exception as exc:  # any failure of the mirror: the record has it, MLflow catches up
            self._lost(exc)
            return None

    def _lost(self, exc: Exception) -> None:
        log.info("tracking call failed", exc_info=True)  # to the run's log: the user gets one line
        if self.down:
            return
        self.down_since = time.monotonic()
        self._next_probe = self.down_since + RETRY_INTERVAL_S
        if self.notify:
            reason = unreachable(self.uri, PROBE_TIMEOUT_S) or describe(exc)  # "Connection refused" says it best
            self.notify(
                f"tracking: MLflow at {self.uri} stopped answering ({reason}); the optimization goes on, "
                f"result.json keeps every trial and MLflow catches up when the server is back{self.hint}"
            )

    def _recovered(self, now_or_never: bool) -> bool:
        now = time.monotonic()
        if now < self._next_probe and not now_or_never:
            return False
        self._next_probe = now + RETRY_INTERVAL_S
        if unreachable(self.uri, PROBE_TIMEOUT_S) is not None:
            return False
        try:
            with self.strict():
                done = self.catch_up() if self.catch_up else ""
        except Exception:  # still the same outage: tried again at the next probe
            log.info("catching up with MLflow failed", exc_info=True)
            return False
        lost_for = now - (self.down_since or now)
        self.down_since = None
        if self.notify:
            self.notify(f"tracking: MLflow at {self.uri} is back after {lost_for:.0f} s; {done}")
        return True
