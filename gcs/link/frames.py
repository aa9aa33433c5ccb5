"""The station's hot-path message layouts on top of the wire layer (:mod:`mavwire`).

pymavlink's parser costs ≈ 20–50 µs per message in pure Python; a fast trial runs the 50 Hz loop
hundreds of times per wall second, so the two 50 Hz telemetry streams (LOCAL_POSITION_NED,
ATTITUDE_QUATERNION) are unpacked here with ``struct`` from :class:`mavwire.Frame` payloads, and
the setpoints are packed here. Everything else is handed to pymavlink's decoder frame by frame.
Framing, CRC, signing and counters live in :mod:`mavwire.frames`.
"""

from __future__ import annotations

import struct

from mavwire.frames import (CRC_EXTRA, MSG_NAME, PAYLOAD_LEN, SIGNING_REJECT_KEYS, Frame, FrameEncoder,  # noqa: F401
                            FrameScanner, crc16, mavlink, scan)

MSG_LOCAL_POSITION_NED = 32
MSG_ATTITUDE_QUATERNION = 31
MSG_ATTITUDE = 30
MSG_SET_ATTITUDE_TARGET = 82
MSG_SET_POSITION_TARGET_LOCAL_NED = 84

LOCAL_POSITION_NED = struct.Struct("<Iffffff")            # time_boot_ms, x, y, z, vx, vy, vz
ATTITUDE_QUATERNION = struct.Struct("<Ifffffff")          # time_boot_ms, q1..q4, p, q, r (no extension)
SET_ATTITUDE_TARGET = struct.Struct("<I4fffffBBB")        # wire order of SET_ATTITUDE_TARGET
SET_POSITION_TARGET_LOCAL_NED = struct.Struct("<IfffffffffffHBBB")
