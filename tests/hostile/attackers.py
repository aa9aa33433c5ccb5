"""Attack processes for the hostile tests, each run as its own process on loopback:

    python -m tests.hostile.attackers flood PORT RATE SECONDS
        RATE msg/s for SECONDS to 127.0.0.1:PORT: half foreign HEARTBEATs (sysid 77..86), half
        STATUSTEXT claiming the vehicle (sysid 1, compid 1); prints the count sent at the end.
    python -m tests.hostile.attackers broken-vehicle PORT SECONDS
        LOCAL_POSITION_NED from sysid 1/compid 1 with absurd values (x = 1e6, vz = 3e38, jumps) at 50 Hz.

Bounded in count and time by their arguments (and a hard cap of 120 s).
"""

from __future__ import annotations

import os
import socket
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402


class _Sink:
    def __init__(self) -> None:
        self.data = b""

    def write(self, b) -> None:
        self.data = bytes(b)


def _encoder(sysid: int, compid: int):
    sink = _Sink()
    return mavlink.MAVLink(sink, srcSystem=sysid, srcComponent=compid), sink


def _frame(mav, sink, msg) -> bytes:
    mav.send(msg)
    return sink.data


def flood(port: int, rate: float, seconds: float) -> int:
    frames = []
    for k in range(10):
        mav, sink = _encoder(77 + k, 1)
        for _ in range(10):
            frames.append(_frame(mav, sink, mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                                0, 0, mavlink.MAV_STATE_ACTIVE)))
    mav, sink = _encoder(1, 1)
    for i in range(100):
        frames.append(_frame(mav, sink, mav.statustext_encode(6, (f"flood {i:03d} " + "x" * 30).encode())))
    order = [frames[i // 2 if i % 2 == 0 else 100 + i // 2] for i in range(200)]
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = ("127.0.0.1", port)
    sent = 0
    t0 = time.monotonic()
    end = t0 + min(seconds, 120.0)
    while True:
        now = time.monotonic()
        if now >= end:
            break
        due = int((now - t0) * rate)
        while sent < due:
            try:
                s.sendto(order[sent % 200], addr)
            except OSError:
                pass
            sent += 1
        time.sleep(0.0005)
    print(sent, flush=True)
    return 0


def broken_vehicle(port: int, seconds: float) -> int:
    mav, sink = _encoder(1, 1)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < min(seconds, 120.0):
        ms = int((time.monotonic() - t0) * 1000) + 10_000
        kind = k % 3
        x, vz = (1e6, 0.0) if kind == 0 else ((0.0, 3e38) if kind == 1 else (3.0, 0.0))
        s.sendto(_frame(mav, sink, mav.local_position_ned_encode(ms, x, 0.0, -1.0, 0.0, 0.0, vz)), ("127.0.0.1", port))
        k += 1
        time.sleep(0.02)
    print(k, flush=True)
    return 0


if __name__ == "__main__":
    what = sys.argv[1]
    if what == "flood":
        sys.exit(flood(int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])))
    if what == "broken-vehicle":
        sys.exit(broken_vehicle(int(sys.argv[2]), float(sys.argv[3])))
    sys.exit(f"unknown attack {what!r}")
