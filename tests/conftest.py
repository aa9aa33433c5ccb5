"""Shared test fixtures.

Tests never use the fixed PX4 SITL ports (14540/14550/14580/18570): several test runs (and
developers) share one machine, so every end-to-end test asks for free loopback ports.
"""

from __future__ import annotations

import socket

import pytest


def free_udp_ports(count: int) -> list[int]:
    """Return ``count`` distinct UDP ports on 127.0.0.1 that were free a moment ago."""
    sockets = []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            sockets.append(s)
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


@pytest.fixture
def udp_ports():
    """A factory: ``udp_ports(4)`` gives four free UDP ports."""
    return free_udp_ports
