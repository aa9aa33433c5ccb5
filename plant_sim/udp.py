"""The simulated vehicle's UDP sockets, PX4 SITL style.

A :class:`UdpTransport` binds a local port and sends every datagram to a fixed remote address
(PX4 SITL: bind 14580 → send 127.0.0.1:14540 for the API/offboard link, bind 18570 → send
127.0.0.1:14550 for the GCS link). Like PX4, it also answers a peer that talks to it from another
address (e.g. a client using ``udpout:`` to the bound port): the most recent such peer receives
copies of everything sent.

Non-blocking; socket errors (ICMP port unreachable when nobody listens, buffer full) are counted,
never raised into the simulation.
"""

from __future__ import annotations

import errno
import socket

#: PX4 SITL ports.
API_BIND_PORT = 14580
API_REMOTE_PORT = 14540
GCS_BIND_PORT = 18570
GCS_REMOTE_PORT = 14550

_MAX_DATAGRAM = 65535


def loopback_datagrams(sock: socket.socket, max_bytes: int, counters: dict[str, int]):
    """Drain a non-blocking socket that serves loopback clients only: yield ``(data, addr)`` for each
    datagram from a 127.x peer until the socket would block; a datagram from anywhere else is dropped
    and counted in ``counters["refused_peers"]``; a transient socket error (e.g. an ICMP port
    unreachable from an earlier reply) skips that read."""
    while True:
        try:
            data, addr = sock.recvfrom(max_bytes)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            continue
        if not addr[0].startswith("127."):
            counters["refused_peers"] += 1
            continue
        yield data, addr


class Datagram(bytes):
    """A received datagram that remembers its sender (``addr``), through any delay queue."""


class UdpTransport:
    """Bind ``bind_host:bind_port``; send to ``remote_host:remote_port`` (+ the last foreign peer)."""

    def __init__(self, bind_port: int, remote_port: int, *, bind_host: str = "0.0.0.0",
                 remote_host: str = "127.0.0.1", max_datagrams_per_recv: int = 4096) -> None:
        self.remote = (remote_host, int(remote_port))
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        except OSError:
            pass
        try:
            self.sock.bind((bind_host, int(bind_port)))
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self.bound = self.sock.getsockname()
        self.peer: tuple[str, int] | None = None
        self.max_datagrams_per_recv = max_datagrams_per_recv
        self.closed = False
        self.counters = {"datagrams_in": 0, "datagrams_out": 0, "send_errors": 0, "recv_errors": 0}

    def fileno(self) -> int:
        return self.sock.fileno()

    def send(self, data: bytes) -> None:
        if self.closed:
            return
        targets = [self.remote] if self.peer is None or self.peer == self.remote else [self.remote, self.peer]
        for target in targets:
            try:
                self.sock.sendto(data, target)
                self.counters["datagrams_out"] += 1
            except OSError:
                self.counters["send_errors"] += 1

    def recv(self) -> list[bytes]:
        if self.closed:
            return []
        out: list[bytes] = []
        for _ in range(self.max_datagrams_per_recv):
            try:
                data, addr = self.sock.recvfrom(_MAX_DATAGRAM)
            except BlockingIOError:
                break
            except OSError as exc:  # e.g. ECONNREFUSED reported for an earlier send
                self.counters["recv_errors"] += 1
                if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK):
                    break
                continue
            self.counters["datagrams_in"] += 1
            if addr != self.remote and addr[1] != self.remote[1]:
                self.peer = (addr[0], addr[1])
            d = Datagram(data)
            d.addr = addr          # who sent it (the commander's setpoint-source check)
            out.append(d)
        return out

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.sock.close()

    def __enter__(self) -> "UdpTransport":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
