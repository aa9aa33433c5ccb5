"""OptiTrack NatNet input through the ``natnet`` client library (``pip install 'quad-gcs[mocap]'``).

:class:`NatNetSource` connects in unicast mode to a Motive (or ``plant-sim serve --natnet``) command
port, asks for the model definitions to map the rigid-body name to its id, and turns each frame of
that body into a :class:`gcs.mocap.frames.MocapPose` in NED. The library receives on its own
threads; poses are queued and a byte is written to a socket pair, so the station's
measurement-synchronous loop can ``select`` on :meth:`fileno` beside the MAVLink socket and wake on
the arrival of each pose.
"""

from __future__ import annotations

import socket
import threading
from collections import deque
from typing import Callable

from gcs.mocap.frames import MocapPose, mocap_to_ned
from gcs.mocap.url import MocapUrl, parse_mocap_url


class MocapUnavailable(RuntimeError):
    """The mocap cannot be read (library missing, no server answering)."""


class NatNetSource:
    """Poses of one rigid body from a NatNet server. ``poll()`` → the poses that arrived since."""

    def __init__(self, url: str | MocapUrl, clock: Callable[[], float], local_ip: str | None = None,
                 connect_timeout_s: float = 10.0, max_queue: int = 256) -> None:
        self.url = parse_mocap_url(url) if isinstance(url, str) else url
        self.clock = clock
        try:
            from natnet import NatNetClient
        except ImportError as exc:  # the optional dependency
            raise MocapUnavailable("NatNet needs the 'natnet' package: pip install 'quad-gcs[mocap]'") from exc
        if local_ip is None:
            local_ip = "127.0.0.1" if self.url.host.startswith("127.") or self.url.host == "localhost" else "0.0.0.0"
        self._client = NatNetClient(server_ip_address=self.url.host, local_ip_address=local_ip,
                                    command_port=self.url.port, use_multicast=False)
        self._client.on_data_frame_received_event.handlers.append(self._on_frame)
        self._client.on_data_description_received_event.handlers.append(self._on_descriptions)
        self._queue: deque[MocapPose] = deque(maxlen=max_queue)
        self._lock = threading.Lock()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self.body_id: int | None = None
        if self.url.body is not None and self.url.body.isdigit():
            self.body_id = int(self.url.body)
        self.bodies: dict[str, int] = {}
        self.frames = 0          # frames of our body received
        self.other_frames = 0    # frames without it (not tracked / other bodies)
        self.invalid = 0         # frames with the body's tracking flag off
        self._started = False
        try:
            self._client.connect(timeout=connect_timeout_s)
        except TimeoutError:
            self._client.shutdown()
            self.close()
            raise MocapUnavailable(f"no NatNet server answered at {self.url.host}:{self.url.port} "
                                   f"within {connect_timeout_s:g} s") from None
        except OSError as exc:
            self.close()
            raise MocapUnavailable(f"NatNet connect to {self.url.host}:{self.url.port}: {exc}") from None
        self._client.run_async()
        self._started = True
        self._client.request_modeldef()

    # library threads ---------------------------------------------------------------------------
    def _on_descriptions(self, desc) -> None:
        bodies = {rb.name: rb.id_num for rb in desc.rigid_bodies if rb.name is not None}
        self.bodies = bodies
        if self.url.body is not None and not self.url.body.isdigit() and self.url.body in bodies:
            self.body_id = bodies[self.url.body]

    def _on_frame(self, frame) -> None:
        received = self.clock()
        bodies = frame.rigid_bodies or ()
        target = self.body_id
        if target is None and self.url.body is not None:
            if not self.bodies:   # the model definitions may have been lost: ask again
                self._client.request_modeldef()
            self.other_frames += 1
            return
        body = None
        for rb in bodies:
            if target is None or rb.id_num == target:
                body = rb
                break
        if body is None:
            self.other_frames += 1
            return
        valid = body.tracking_valid is not False
        if not valid:
            self.invalid += 1
            return   # Motive sends the last pose with the flag off when it loses the body: not a sample
        position, q = mocap_to_ned(body.pos, body.rot, self.url.up)
        pose = MocapPose(t=float(frame.suffix.timestamp), received=received, position_ned=position,
                         q_wxyz=q, frame=int(frame.prefix.frame_number), valid=valid)
        with self._lock:
            self._queue.append(pose)
        self.frames += 1
        try:
            self._wake_w.send(b"\0")
        except OSError:
            pass

    # station side ------------------------------------------------------------------------------
    def fileno(self) -> int:
        """Readable when a pose has arrived (select on it beside the MAVLink socket)."""
        return self._wake_r.fileno()

    def poll(self) -> list[MocapPose]:
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, OSError):
            pass
        with self._lock:
            poses = list(self._queue)
            self._queue.clear()
        return poses

    def close(self) -> None:
        if self._started:
            self._started = False
            try:
                self._client.shutdown()
            except Exception:
                pass
        for s in (self._wake_r, self._wake_w):
            try:
                s.close()
            except OSError:
                pass


def open_mocap(url: str, clock: Callable[[], float], **kwargs) -> NatNetSource:
    """The source for a mocap URL (only ``natnet://`` today)."""
    parsed = parse_mocap_url(url)
    return NatNetSource(parsed, clock, **kwargs)
