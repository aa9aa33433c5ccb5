"""Shared test fixtures.

Tests never use the fixed PX4 SITL ports (14540/14550/14580/18570): several test runs (and
developers) share one machine, so every end-to-end test asks for free loopback ports.
"""

from __future__ import annotations

import pytest

from plant_sim.process import free_udp_ports


@pytest.fixture
def udp_ports():
    """A factory: ``udp_ports(4)`` gives four free UDP ports."""
    return free_udp_ports
