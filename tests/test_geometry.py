"""quadcommon.geometry: the shared constants and quaternion helpers, and that they are defined once."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from quadcommon.geometry import GRAVITY, quaternion_to_euler, quaternion_to_euler_deg, yaw_of

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("gcs", "plant_sim", "mavwire", "quadcommon", "px4lib", "flightlaws", "bench")


def _q_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """ZYX Euler angles → (w, x, y, z), written out independently of the code under test."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def test_gravity_is_standard_gravity():
    assert GRAVITY == 9.80665


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0), (-1.2, 0.7, -2.9), (0.1, 1.4, 3.0)])
def test_quaternion_to_euler_inverts_zyx(rpy):
    q = _q_from_euler(*rpy)
    assert quaternion_to_euler(q) == pytest.approx(rpy, abs=1e-12)
    assert yaw_of(q) == pytest.approx(rpy[2], abs=1e-12)
    assert quaternion_to_euler_deg(q) == pytest.approx(tuple(math.degrees(a) for a in rpy), abs=1e-9)


def test_pitch_saturates_at_gimbal_lock_and_unknown_attitude_is_none():
    q = _q_from_euler(0.0, math.pi / 2, 0.0)
    q = tuple(c * (1.0 + 1e-9) for c in q)   # a hair past |sin pitch| = 1: asin must not raise
    assert quaternion_to_euler(q)[1] == pytest.approx(math.pi / 2, abs=1e-4)
    assert quaternion_to_euler_deg(None) is None


def _project_sources() -> list[Path]:
    return sorted(p for top in PACKAGES for p in (ROOT / top).rglob("*.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("pattern, home", [
    (r"9\.80665|9\.81\b", "quadcommon/geometry.py"),
    (r"^\s*Vec3\s*=", "quadcommon/geometry.py"),
    (r"environ(\.setdefault\(|\[)\s*[\"']MAVLINK20", "mavwire/frames.py"),
    (r"atan2\(2(\.0)? \* \(w \* z \+ x \* y\)", "quadcommon/geometry.py"),
])
def test_defined_once(pattern, home):
    """Each constant/helper is written in one module; the others import it (numba kernels too)."""
    rx = re.compile(pattern, re.MULTILINE)
    found = [str(p.relative_to(ROOT)) for p in _project_sources() if rx.search(p.read_text(encoding="utf-8"))]
    assert found == [home]
