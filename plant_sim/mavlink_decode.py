"""The simulated PX4's receive side on top of the wire layer: frames (:mod:`mavwire`) decoded into
light message objects with pymavlink's field names.

:class:`FrameParser` owns one :class:`mavwire.FrameScanner` (its counters, one meaning on both
sides of the link, see :mod:`mavwire.frames`) plus ``decode_errors``.
"""

from __future__ import annotations

import struct
from typing import Any

from mavwire.frames import Frame, FrameScanner
from plant_sim.telemetry import mavlink, pack_plan


#: a decoded frame is the wire layer's Frame with its message attached (``frame.msg``)
DecodedFrame = Frame


class Decoded:
    """A decoded message: its fields as attributes (pymavlink's names), ``get_type()`` its name.

    Lighter than a pymavlink message object (the fast path decodes ≈ 100 frames per simulated
    second); arrays are lists, char fields str."""

    __slots__ = ("__dict__",)

    def __init__(self, msgname: str, fields: dict[str, Any]) -> None:
        self.__dict__.update(fields)
        self.__dict__["_msgname"] = msgname

    def get_type(self) -> str:
        return self._msgname  # type: ignore[attr-defined]

    def __repr__(self) -> str:
        fields = {k: v for k, v in self.__dict__.items() if k != "_msgname"}
        return f"{self._msgname} {fields}"  # type: ignore[attr-defined]


class _UnpackPlan:
    __slots__ = ("name", "struct", "size", "items", "crc_extra", "simple_names")

    def __init__(self, msgid: int) -> None:
        plan = pack_plan(msgid)
        cls = plan.cls
        self.name = cls.msgname
        self.struct = plan.struct
        self.size = plan.struct.size
        self.items = tuple((cls.fieldnames[d], length, is_char) for d, length, is_char in plan.items)
        self.crc_extra = plan.crc_extra
        simple = all(length == 0 and not is_char for _, length, is_char in self.items)
        self.simple_names = tuple(name for name, _, _ in self.items) if simple else None

    def decode(self, payload: bytes) -> Decoded:
        if len(payload) < self.size:
            payload = payload + bytes(self.size - len(payload))  # MAVLink 2 zero-truncation
        elif len(payload) > self.size:
            payload = payload[:self.size]  # extensions this dialect does not know
        values = self.struct.unpack(payload)
        if self.simple_names is not None:
            return Decoded(self.name, dict(zip(self.simple_names, values)))
        fields: dict[str, Any] = {}
        pos = 0
        for name, length, is_char in self.items:
            if length:
                fields[name] = list(values[pos:pos + length])
                pos += length
            elif is_char:
                fields[name] = values[pos].split(b"\x00", 1)[0].decode("utf-8", "replace")
                pos += 1
            else:
                fields[name] = values[pos]
                pos += 1
        return Decoded(self.name, fields)


_UNPACK: dict[int, _UnpackPlan] = {}


def _unpack_plan(msgid: int) -> _UnpackPlan | None:
    plan = _UNPACK.get(msgid)
    if plan is None:
        if msgid not in mavlink.mavlink_map:
            return None
        plan = _UNPACK[msgid] = _UnpackPlan(msgid)
    return plan


class FrameParser:
    """Decodes datagrams (or, with ``stream=True``, a byte stream) into frames with ``msg`` set; never raises.

    ``counters`` are the scanner's (``frames``, ``bad_crc``, ``truncated``, ``unknown_msgid``,
    ``garbage_bytes``, ``signed``, signing refusals …) plus ``decode_errors``. ``signing``: a
    :class:`mavwire.signing.SigningContext` (None: accept everything, PX4 without a key).
    """

    MAX_SCAN_BYTES = FrameScanner.max_scan_bytes

    def __init__(self, *, signing=None, stream: bool = False) -> None:
        self.scanner = FrameScanner(stream=stream, signing=signing, decode=decode_payload)
        self.counters = self.scanner.counters
        self.parse = self.scanner.scan  # frames with ``msg`` decoded (undecodable ones counted, dropped)


def decode_payload(msgid: int, payload: bytes) -> Decoded:
    """The message of one frame (payload zero-filled to the message's full length by the scanner)."""
    return (_UNPACK.get(msgid) or _unpack_plan(msgid)).decode(payload)


__all__ = ["FrameParser", "DecodedFrame", "Decoded"]
