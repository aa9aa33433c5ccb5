"""The sim's motion capture as a real OptiTrack NatNet stream on loopback (``plant-sim serve --natnet``).

A small NatNet *server* in the role of Motive, unicast mode, protocol 3.1:

- command socket bound to ``127.0.0.1:PORT`` (Motive's default command port is 1510);
- a client's ``NAT_CONNECT`` (id 0) is answered with ``NAT_SERVERINFO`` (id 1: application name,
  256 bytes; server version and NatNet version, 4 bytes each) and registers the client; any
  request (``NAT_KEEPALIVE`` 10, ``NAT_REQUEST_MODELDEF`` 4, …) keeps it registered; a client not
  heard for :attr:`NatNetServer.CLIENT_TIMEOUT_S` is dropped;
- ``NAT_REQUEST_MODELDEF`` is answered with ``NAT_MODELDEF`` (id 5): one rigid-body description
  (name, id, parent −1, zero offset, no markers);
- every mocap sample of the vehicle (``SimRuntime.add_mocap_listener``) becomes one
  ``NAT_FRAMEOFDATA`` (id 7) sent to every registered client at the sample's availability time:
  frame number, no marker sets / unlabeled markers, one rigid body (id, position, quaternion
  qx qy qz qw, mean marker error, params bit 0 = tracking valid), no skeletons / labeled markers /
  force plates / devices, the suffix (timecode 0, timestamp = the mocap's own capture time in s,
  three 64-bit high-resolution stamps in µs, params 0).

All integers and floats little-endian, as Motive sends them. Coordinates are Motive's default
**Y-up** frame (x forward, y up, z right, metres) or **Z-up** (x forward, y left, z up) with
``up="z"``: the conversions from NED are the inverses of the ones PX4's external-vision guide gives
for OptiTrack (``gcs.mocap.frames``).
"""

from __future__ import annotations

import socket
import struct
import time
from typing import Iterable

import numpy as np

from plant_sim.udp import loopback_datagrams

NAT_CONNECT, NAT_SERVERINFO, NAT_REQUEST, NAT_RESPONSE = 0, 1, 2, 3
NAT_REQUEST_MODELDEF, NAT_MODELDEF, NAT_REQUEST_FRAMEOFDATA, NAT_FRAMEOFDATA = 4, 5, 6, 7
NAT_MESSAGESTRING, NAT_DISCONNECT, NAT_KEEPALIVE = 8, 9, 10
NAT_UNRECOGNIZED_REQUEST = 100

PROTOCOL_VERSION = (3, 1, 0, 0)
SERVER_VERSION = (3, 1, 0, 0)
DEFAULT_COMMAND_PORT = 1510
DATASET_RIGID_BODY = 1


def ned_to_mocap(position_ned, q_wxyz, up: str = "y"):
    """NED position / body→world quaternion → the mocap frame's (position xyz, quaternion xyzw)."""
    n, e, d = (float(v) for v in position_ned)
    w, x, y, z = (float(v) for v in q_wxyz)
    if up == "y":   # x_m = n, y_m = −d, z_m = e  (inverse of PX4's x=x_m, y=z_m, z=−y_m)
        return (n, -d, e), (x, -z, y, w)
    if up == "z":   # x_m = n, y_m = −e, z_m = −d
        return (n, -e, -d), (x, -y, -z, w)
    raise ValueError(f"up must be 'y' or 'z' (got {up!r})")


def _packet(message_id: int, payload: bytes) -> bytes:
    return struct.pack("<HH", message_id, len(payload)) + payload


def encode_server_info(app_name: str = "plant_sim") -> bytes:
    name = app_name.encode("utf-8")[:255].ljust(256, b"\0")
    return _packet(NAT_SERVERINFO, name + bytes(SERVER_VERSION) + bytes(PROTOCOL_VERSION))


def encode_model_def(bodies: Iterable[tuple[str, int]]) -> bytes:
    bodies = list(bodies)
    out = [struct.pack("<I", len(bodies))]
    for name, body_id in bodies:
        out.append(struct.pack("<I", DATASET_RIGID_BODY))
        out.append(name.encode("utf-8") + b"\0")
        out.append(struct.pack("<Ii3fI", body_id, -1, 0.0, 0.0, 0.0, 0))   # id, parent, offset, 0 markers
    return _packet(NAT_MODELDEF, b"".join(out))


def encode_frame(frame_number: int, bodies: Iterable[tuple[int, tuple, tuple, bool]], timestamp_s: float,
                 stamp_us: int = 0, marker_error_m: float = 0.0005) -> bytes:
    """One NAT_FRAMEOFDATA (NatNet 3.1): ``bodies`` = (id, (x, y, z), (qx, qy, qz, qw), tracking_valid)."""
    bodies = list(bodies)
    out = [struct.pack("<IIII", frame_number & 0xFFFFFFFF, 0, 0, len(bodies))]  # prefix, marker sets, unlabeled
    for body_id, pos, quat, valid in bodies:
        out.append(struct.pack("<I3f4ffH", body_id, *pos, *quat, marker_error_m, 1 if valid else 0))
    out.append(struct.pack("<III", 0, 0, 0))   # skeletons, labeled markers, force plates
    out.append(struct.pack("<I", 0))           # devices
    stamp = int(stamp_us) & 0xFFFFFFFFFFFFFFFF
    out.append(struct.pack("<IIdQQQH", 0, 0, float(timestamp_s), stamp, stamp, stamp, 0))
    return _packet(NAT_FRAMEOFDATA, b"".join(out))


class NatNetServer:
    """Motive-like unicast NatNet server on loopback; feed it with :meth:`publish` (a mocap listener)."""

    CLIENT_TIMEOUT_S = 5.0

    def __init__(self, port: int = DEFAULT_COMMAND_PORT, body_name: str = "quad", body_id: int = 1,
                 host: str = "127.0.0.1", up: str = "y", monotonic=time.monotonic) -> None:
        ned_to_mocap((0, 0, 0), (1, 0, 0, 0), up)   # validates ``up``
        self.body_name, self.body_id, self.up = body_name, int(body_id), up
        self._monotonic = monotonic
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, int(port)))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.clients: dict[tuple[str, int], float] = {}
        self.frame_number = 0
        self.enabled = True       # False: no frames leave (a scripted mocap dropout)
        self.counters = {"requests": 0, "frames_sent": 0, "frames_dropped": 0, "refused_peers": 0,
                         "bad_requests": 0}

    def fileno(self) -> int:
        return self.sock.fileno()

    def poll(self) -> int:
        """Answer every pending request (non-blocking); returns how many were handled."""
        handled = 0
        now = self._monotonic()
        for data, addr in loopback_datagrams(self.sock, 65535, self.counters):
            if len(data) < 4:
                self.counters["bad_requests"] += 1
                continue
            handled += 1
            self.counters["requests"] += 1
            message_id = struct.unpack_from("<H", data)[0]
            if message_id == NAT_DISCONNECT:
                self.clients.pop(addr, None)
                continue
            self.clients[addr] = now
            reply = None
            if message_id == NAT_CONNECT:
                reply = encode_server_info()
            elif message_id == NAT_REQUEST_MODELDEF:
                reply = encode_model_def([(self.body_name, self.body_id)])
            elif message_id == NAT_REQUEST:
                reply = _packet(NAT_RESPONSE, struct.pack("<i", 0))
            elif message_id != NAT_KEEPALIVE:
                reply = _packet(NAT_UNRECOGNIZED_REQUEST, b"")
            if reply is not None:
                self._send(reply, addr)
        for addr, seen in list(self.clients.items()):
            if now - seen > self.CLIENT_TIMEOUT_S:
                del self.clients[addr]
        return handled

    def _send(self, data: bytes, addr) -> bool:
        try:
            self.sock.sendto(data, addr)
            return True
        except OSError:
            return False

    def publish(self, samples) -> None:
        """Send one frame per :class:`plant_sim.state.MocapSample` to every client (the listener hook)."""
        for s in samples:
            self.frame_number += 1
            if not self.enabled:
                self.counters["frames_dropped"] += 1
                continue
            valid = bool(np.all(np.isfinite(s.position_ned)))
            pos, quat = ned_to_mocap(s.position_ned, s.q_wxyz, self.up)
            data = encode_frame(self.frame_number, [(self.body_id, pos, quat, valid)], float(s.t),
                                stamp_us=int(round(float(s.t) * 1e6)))
            for addr in list(self.clients):
                if self._send(data, addr):
                    self.counters["frames_sent"] += 1

    def close(self) -> None:
        self.sock.close()
