"""MAVLink 2 message signing (mavlink.io "Message Signing"; PX4 mavlink_sign_control.cpp).

A signed frame sets incompat flag 0x01 and appends 13 bytes: ``link_id`` (1), ``timestamp`` (6, LE;
units of 10 µs since 2015-01-01 00:00 GMT) and ``signature`` (6) = the first 48 bits of
SHA-256(secret_key(32) + header + payload + CRC + link_id + timestamp).

Receiving with a key set (:meth:`SigningContext.accept`):

- an unsigned frame is refused (``unsigned_rejected``) unless its message is in
  :data:`UNSIGNED_ALLOWED` (PX4's list: RADIO_STATUS, ADSB_VEHICLE, COLLISION);
- a wrong signature is refused (``bad_signature``);
- per stream (link_id, sysid, compid) the timestamp must be newer than the last accepted one
  (``replay``); a stream's first frame may not be more than one minute behind our own timestamp
  (``old_timestamp``, the spec's rule for a new stream).

Our timestamp (:meth:`SigningContext.next_timestamp`): the spec's rule for a system with a clock —
the wall clock in 10 µs units, and always at least one more than the last timestamp sent or
accepted, so it never repeats. Restarts are covered by the wall clock (a restarted side's
timestamps are newer than anything it sent before, as long as it sent fewer than 100,000 frames a
second, i.e. stayed ahead of the clock by less than the restart takes); a state file is not needed
and cannot go stale or be left read-only. Without a key nothing is signed and everything is accepted
(PX4 with signing not initialised); an all-zero key means no key, as in PX4's SETUP_SIGNING.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path

#: 2015-01-01 00:00:00 GMT in Unix seconds
EPOCH_2015 = 1420070400
#: PX4 accepts these unsigned even when signing is required (mavlink_sign_control.cpp)
UNSIGNED_ALLOWED = frozenset({109, 246, 247})  # RADIO_STATUS, ADSB_VEHICLE, COLLISION
#: a new stream's first timestamp may lag our own by at most this (10 µs units): one minute
NEW_STREAM_MAX_LAG = 6_000_000
KEY_LEN = 32


class SigningKeyError(ValueError):
    """A signing key that cannot be used: ``file`` (or "key"), ``reason``; str() = "FILE: reason"."""

    def __init__(self, file: str, reason: str) -> None:
        self.file = str(file)
        self.reason = reason
        super().__init__(f"{self.file}: {reason}")


def parse_key(text: str, source: str = "key") -> bytes:
    """32 bytes from 64 hex characters (surrounding whitespace allowed)."""
    s = text.strip()
    if len(s) != 2 * KEY_LEN:
        raise SigningKeyError(source, f"expected 64 hex characters (a 32-byte secret), got {len(s)} characters")
    try:
        key = bytes.fromhex(s)
    except ValueError:
        raise SigningKeyError(source, "not hexadecimal (expected 64 characters 0-9a-f)") from None
    if key == bytes(KEY_LEN):
        raise SigningKeyError(source, "the all-zero key disables signing; use a random secret")
    return key


def load_key(path: str | Path) -> bytes:
    """Read a key file (64 hex characters); :class:`SigningKeyError` names the file and the reason."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(str(p), f"cannot read the signing key: {exc.strerror or exc}") from None
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError:
        raise SigningKeyError(str(p), "not a text file (expected 64 hex characters)") from None
    return parse_key(text, str(p))


def wall_timestamp(now_s: float | None = None) -> int:
    """The signing timestamp of a wall-clock instant (10 µs units since 2015-01-01 GMT)."""
    t = time.time() if now_s is None else now_s
    return max(int((t - EPOCH_2015) * 100_000), 0)


class SigningContext:
    """One side's signing state: the key, our timestamp, the streams' last timestamps.

    Shared by the encoders (:meth:`signature`) and scanners (:meth:`accept`) of all links of one
    endpoint, as PX4 shares one key and one timestamp over its mavlink instances.
    """

    def __init__(self, key: bytes | None = None, *, wall_clock=time.time,
                 unsigned_allowed: frozenset[int] = UNSIGNED_ALLOWED) -> None:
        self.key: bytes | None = None
        self.timestamp = 0
        self.streams: dict[tuple[int, int, int], int] = {}
        self.unsigned_allowed = unsigned_allowed
        self._wall_clock = wall_clock
        self.set_key(key)

    def set_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Install (or with None / all zeros, remove) the secret; forget the streams."""
        if key is not None and len(key) != KEY_LEN:
            raise ValueError(f"signing key must be {KEY_LEN} bytes, got {len(key)}")
        self.key = None if key is None or key == bytes(KEY_LEN) else bytes(key)
        self.timestamp = max(self.timestamp, int(initial_timestamp))
        self.streams.clear()

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def next_timestamp(self) -> int:
        ts = wall_timestamp(self._wall_clock())
        if ts <= self.timestamp:
            ts = self.timestamp + 1
        self.timestamp = ts
        return ts

    def _digest(self, signed_part: bytes) -> bytes:
        return hashlib.sha256(self.key + signed_part).digest()[:6]  # type: ignore[operator]

    def signature(self, frame: bytes, link_id: int) -> bytes:
        """The 13 bytes to append to ``frame`` (header with the signed flag set, payload, CRC)."""
        ts = self.next_timestamp()
        tail = bytes((link_id & 0xFF,)) + ts.to_bytes(6, "little")
        return tail + self._digest(frame + tail)

    def accept(self, raw: bytes, msgid: int, sysid: int, compid: int, signed: bool, counters: dict) -> bool:
        """The receive policy for one CRC-checked frame; refusals are counted in ``counters``."""
        if self.key is None:
            return True
        if not signed:
            if msgid in self.unsigned_allowed:
                return True
            counters["unsigned_rejected"] += 1
            return False
        if raw[0] != 0xFD or self._digest(raw[:-6]) != raw[-6:]:
            counters["bad_signature"] += 1
            return False
        link_id = raw[-13]
        ts = int.from_bytes(raw[-12:-6], "little")
        stream = (link_id, sysid, compid)
        last = self.streams.get(stream)
        if last is None:
            if ts + NEW_STREAM_MAX_LAG < self.timestamp:
                counters["old_timestamp"] += 1
                return False
        elif ts <= last:
            counters["replay"] += 1
            return False
        self.streams[stream] = ts
        if ts > self.timestamp:
            self.timestamp = ts
        return True


__all__ = ["SigningContext", "SigningKeyError", "load_key", "parse_key", "wall_timestamp", "UNSIGNED_ALLOWED",
           "EPOCH_2015", "KEY_LEN"]
