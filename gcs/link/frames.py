"""MAVLink frame scanning and encoding on the ground station's hot path (no message objects).

pymavlink's parser costs ≈ 20–50 µs per message in pure Python; a fast trial runs the 50 Hz loop
hundreds of times per wall second, so the two 50 Hz telemetry streams (LOCAL_POSITION_NED,
ATTITUDE_QUATERNION) are unpacked here with ``struct`` after a CRC check, and the setpoints are
packed here. Everything else is handed to pymavlink's decoder frame by frame.

Wire format (MAVLink 2): ``FD len incompat compat seq sysid compid msgid(3, LE) payload crc(2, LE)
[signature(13)]``; the CRC is CRC-16/MCRF4XX over everything after the magic byte plus the
message's CRC_EXTRA. MAVLink 2 trims trailing zero bytes of the payload (receivers zero-fill).
MAVLink 1: ``FE len seq sysid compid msgid payload crc``.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

try:  # the C implementation pymavlink itself uses when installed
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - depends on the environment
    _mcrf4xx = None
from pymavlink.generator.mavcrc import x25crc as _x25crc  # noqa: E402

MAGIC_V2 = 0xFD
MAGIC_V1 = 0xFE
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01

# msgid -> (CRC_EXTRA, full payload length) for every message of the dialect
CRC_EXTRA: dict[int, int] = {}
PAYLOAD_LEN: dict[int, int] = {}
MSG_NAME: dict[int, str] = {}
for _id, _cls in mavlink.mavlink_map.items():
    CRC_EXTRA[_id] = _cls.crc_extra
    PAYLOAD_LEN[_id] = _cls.unpacker.size
    MSG_NAME[_id] = _cls.msgname

MSG_LOCAL_POSITION_NED = 32
MSG_ATTITUDE_QUATERNION = 31
MSG_ATTITUDE = 30
MSG_SET_ATTITUDE_TARGET = 82
MSG_SET_POSITION_TARGET_LOCAL_NED = 84

LOCAL_POSITION_NED = struct.Struct("<Iffffff")            # time_boot_ms, x, y, z, vx, vy, vz
ATTITUDE_QUATERNION = struct.Struct("<Ifffffff")          # time_boot_ms, q1..q4, p, q, r (no extension)
SET_ATTITUDE_TARGET = struct.Struct("<I4fffffBBB")        # wire order of SET_ATTITUDE_TARGET
SET_POSITION_TARGET_LOCAL_NED = struct.Struct("<IfffffffffffHBBB")


def crc16(data: bytes) -> int:
    """CRC-16/MCRF4XX (MAVLink's X.25 checksum)."""
    if _mcrf4xx is not None:
        return _mcrf4xx(data)
    return _x25crc(data).crc


class Frame:
    """One checked frame inside a datagram: ids, sequence and a view of the payload (zero-filled)."""

    __slots__ = ("msgid", "sysid", "compid", "seq", "raw", "payload")

    def __init__(self, msgid: int, sysid: int, compid: int, seq: int, raw: bytes, payload: bytes) -> None:
        self.msgid = msgid
        self.sysid = sysid
        self.compid = compid
        self.seq = seq
        self.raw = raw          # the whole frame as received (for the tlog and pymavlink)
        self.payload = payload  # zero-filled to the message's full length


def scan(data: bytes) -> tuple[list[Frame], int]:
    """Split one datagram into CRC-checked frames; returns (frames, number of malformed pieces).

    Garbage runs, bad CRCs, truncated frames, unknown message ids and bad incompat flags count
    as malformed; scanning resynchronises on the next magic byte.
    """
    frames: list[Frame] = []
    bad = 0
    n = len(data)
    i = 0
    in_garbage = False
    while i < n:
        magic = data[i]
        if magic == MAGIC_V2:
            if n - i < 12:
                bad += 1
                break
            plen = data[i + 1]
            incompat = data[i + 2]
            if incompat & ~IFLAG_SIGNED:
                bad += 1
                i += 1
                continue
            end = i + 12 + plen + (SIGNATURE_LEN if incompat & IFLAG_SIGNED else 0)
            if end > n:
                bad += 1
                i += 1
                continue
            msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            extra = CRC_EXTRA.get(msgid)
            body_end = i + 10 + plen
            if extra is None or crc16(data[i + 1:body_end] + bytes((extra,))) != (data[body_end] | (data[body_end + 1] << 8)):
                bad += 1
                i += 1
                continue
            full = PAYLOAD_LEN[msgid]
            payload = data[i + 10:body_end]
            if plen < full:
                payload = payload + bytes(full - plen)
            frames.append(Frame(msgid, data[i + 5], data[i + 6], data[i + 4], data[i:end], payload))
            i = end
            in_garbage = False
        elif magic == MAGIC_V1:
            if n - i < 8:
                bad += 1
                break
            plen = data[i + 1]
            end = i + 8 + plen
            msgid = data[i + 5]
            extra = CRC_EXTRA.get(msgid)
            if end > n or extra is None or crc16(data[i + 1:i + 6 + plen] + bytes((extra,))) != (
                    data[end - 2] | (data[end - 1] << 8)):
                bad += 1
                i += 1
                continue
            full = PAYLOAD_LEN[msgid]
            payload = data[i + 6:i + 6 + plen]
            if plen < full:
                payload = payload + bytes(full - plen)
            frames.append(Frame(msgid, data[i + 3], data[i + 4], data[i + 2], data[i:end], payload))
            i = end
            in_garbage = False
        else:
            if not in_garbage:
                bad += 1
                in_garbage = True
            i += 1
    return frames, bad


class FrameEncoder:
    """Packs MAVLink 2 frames with one sequence counter (shared with a pymavlink encoder ``mav``)."""

    def __init__(self, mav) -> None:
        self.mav = mav  # pymavlink MAVLink object: its srcSystem/srcComponent/seq are used and advanced

    def encode(self, msgid: int, payload: bytes) -> bytes:
        trimmed = payload.rstrip(b"\0") or payload[:1]  # MAVLink 2 payload truncation (≥ 1 byte)
        mav = self.mav
        header = bytes((MAGIC_V2, len(trimmed), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                        msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16))
        crc = crc16(header[1:] + trimmed + bytes((CRC_EXTRA[msgid],)))
        mav.seq = (mav.seq + 1) & 0xFF
        mav.total_packets_sent += 1
        return header + trimmed + bytes((crc & 0xFF, crc >> 8))

    def iter_frames(self, data: bytes) -> Iterator[Frame]:  # convenience for tests
        return iter(scan(data)[0])
