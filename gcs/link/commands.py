"""A non-blocking COMMAND_LONG sender: send, match the COMMAND_ACK over later ticks, retry.

Usage (all on the station's clock, nothing blocks)::

    handle = sender.send(MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0], now)
    ...           # every tick: sender.tick(now); every COMMAND_ACK: sender.on_ack(msg, now)
    if handle.done: print(handle.result)      # CommandResult.ACCEPTED, DENIED, TIMEOUT, ...

Retries resend the same command with ``confirmation`` incremented (MAVLink's rule), after
``timeout_s`` without an ACK, up to ``retries`` times, then the result is TIMEOUT. An
IN_PROGRESS ack extends the wait. MAVLink matches ACKs by command id only, so a new command
with the same id supersedes (CANCELLED) an older one still waiting.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence

MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_LAND = 21
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
FORCE_DISARM_MAGIC = 21196.0  # param2 of ARM_DISARM: force (kill in flight)


class CommandResult(enum.Enum):
    """The outcome of a command, MAV_RESULT plus the sender's own outcomes."""

    PENDING = "pending"
    ACCEPTED = "accepted"                       # MAV_RESULT_ACCEPTED (0)
    TEMPORARILY_REJECTED = "temporarily rejected"  # 1
    DENIED = "denied"                           # 2
    UNSUPPORTED = "unsupported"                 # 3
    FAILED = "failed"                           # 4
    IN_PROGRESS = "in progress"                 # 5 (never final)
    CANCELLED = "cancelled"                     # 6, or superseded by a newer command
    TIMEOUT = "timeout"                         # no ACK after all retries

    @property
    def ok(self) -> bool:
        return self is CommandResult.ACCEPTED


_MAV_RESULT = {0: CommandResult.ACCEPTED, 1: CommandResult.TEMPORARILY_REJECTED, 2: CommandResult.DENIED,
               3: CommandResult.UNSUPPORTED, 4: CommandResult.FAILED, 5: CommandResult.IN_PROGRESS,
               6: CommandResult.CANCELLED}


class CommandHandle:
    """A future-like view of one command: ``done``, ``result``, ``attempts``, callbacks."""

    def __init__(self, command: int, params: Sequence[float], timeout_s: float, retries: int,
                 sent_at: float, callback: Callable[["CommandHandle"], None] | None) -> None:
        self.command = command
        self.params = tuple(float(p) for p in params)
        self.timeout_s = timeout_s
        self.retries = retries
        self.attempts = 1
        self.first_sent_at = sent_at
        self.last_sent_at = sent_at
        self.finished_at: float | None = None
        self.result = CommandResult.PENDING
        self.result_param2: int | None = None
        self._callbacks: list[Callable[[CommandHandle], None]] = [callback] if callback else []

    @property
    def done(self) -> bool:
        return self.result not in (CommandResult.PENDING, CommandResult.IN_PROGRESS)

    @property
    def accepted(self) -> bool:
        return self.result is CommandResult.ACCEPTED

    def add_done_callback(self, fn: Callable[["CommandHandle"], None]) -> None:
        if self.done:
            fn(self)
        else:
            self._callbacks.append(fn)

    def _finish(self, result: CommandResult, now: float) -> None:
        self.result = result
        self.finished_at = now
        for fn in self._callbacks:
            fn(self)
        self._callbacks.clear()

    def __repr__(self) -> str:
        return f"CommandHandle(command={self.command}, result={self.result.name}, attempts={self.attempts})"


class CommandSender:
    """Sends COMMAND_LONG through ``send_command(command, params, confirmation)`` and tracks ACKs.

    ``send_command`` is supplied by the link (it encodes and writes the frame). Defaults
    follow MAVSDK: 0.5 s timeout, 3 retries.
    """

    def __init__(self, send_command: Callable[[int, tuple[float, ...], int], None],
                 timeout_s: float = 0.5, retries: int = 3) -> None:
        self._send_command = send_command
        self.timeout_s = timeout_s
        self.retries = retries
        self._pending: dict[int, CommandHandle] = {}
        self.unmatched_acks = 0

    def send(self, command: int, params: Sequence[float], now: float, *, timeout_s: float | None = None,
             retries: int | None = None, callback: Callable[[CommandHandle], None] | None = None) -> CommandHandle:
        """Send ``command`` with up to 7 params now; returns its handle (never blocks)."""
        p = list(params)[:7]
        p += [0.0] * (7 - len(p))
        handle = CommandHandle(command, p, self.timeout_s if timeout_s is None else timeout_s,
                               self.retries if retries is None else retries, now, callback)
        old = self._pending.pop(command, None)
        if old is not None:
            old._finish(CommandResult.CANCELLED, now)
        self._pending[command] = handle
        self._send_command(command, handle.params, 0)
        return handle

    def pending(self, command: int) -> CommandHandle | None:
        return self._pending.get(command)

    def on_ack(self, command: int, result: int, now: float, result_param2: int | None = None) -> CommandHandle | None:
        """Feed one COMMAND_ACK (already checked to come from the target); returns the matched handle."""
        handle = self._pending.get(command)
        if handle is None:
            self.unmatched_acks += 1
            return None
        outcome = _MAV_RESULT.get(int(result), CommandResult.FAILED)
        handle.result_param2 = result_param2
        if outcome is CommandResult.IN_PROGRESS:
            handle.result = CommandResult.IN_PROGRESS
            handle.last_sent_at = now  # progress restarts the wait
            return handle
        del self._pending[command]
        handle._finish(outcome, now)
        return handle

    def tick(self, now: float) -> None:
        """Resend commands whose ACK is overdue (confirmation + 1); time out exhausted ones."""
        for command, handle in list(self._pending.items()):
            if now - handle.last_sent_at < handle.timeout_s:
                continue
            if handle.result is CommandResult.IN_PROGRESS:
                # a long-running command: keep waiting without resending, but not forever
                if now - handle.last_sent_at > 10 * handle.timeout_s:
                    del self._pending[command]
                    handle._finish(CommandResult.TIMEOUT, now)
                continue
            if handle.attempts > handle.retries:
                del self._pending[command]
                handle._finish(CommandResult.TIMEOUT, now)
                continue
            confirmation = handle.attempts  # 0 first, then 1, 2, ...
            handle.attempts += 1
            handle.last_sent_at = now
            self._send_command(command, handle.params, min(confirmation, 255))

    def cancel_all(self, now: float) -> None:
        for handle in list(self._pending.values()):
            handle._finish(CommandResult.CANCELLED, now)
        self._pending.clear()
