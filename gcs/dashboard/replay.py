"""A station handle that replays prepared snapshots — deterministic telemetry for layout tests
and for previewing the dashboard without a vehicle (``python -m gcs.dashboard.replay``).

``ReplayHandle(snapshots)`` returns the next snapshot on every ``snapshot()`` call and then keeps
returning the last one; command methods are recorded in ``commands`` (they do not fly anything).
``sample_flight()`` builds a deterministic hover-in-wind sequence (NED, SI units).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from gcs.snapshot import (ControllerSummary, Event, LinkSummary, MotionSummary, StationSnapshot,
                          VehicleSummary)


class ReplayHandle:
    """Replays ``snapshots`` one per ``snapshot()`` call, then holds the last; records commands."""

    def __init__(self, snapshots: Sequence[StationSnapshot]) -> None:
        if not snapshots:
            raise ValueError("ReplayHandle needs at least one snapshot")
        self._snapshots = list(snapshots)
        self._index = 0
        self._lock = threading.Lock()
        self.commands: list[tuple[str, tuple[Any, ...]]] = []
        self.fans_on = bool(snapshots[-1].sim_fans_on)

    @property
    def exhausted(self) -> bool:
        """True once the last snapshot has been handed out."""
        return self._index >= len(self._snapshots)

    def snapshot(self) -> StationSnapshot:
        with self._lock:
            snap = self._snapshots[min(self._index, len(self._snapshots) - 1)]
            self._index += 1
            return snap

    def _record(self, name: str, *args: Any) -> None:
        with self._lock:
            self.commands.append((name, args))

    def arm(self) -> None: self._record("arm")
    def takeoff(self, alt_m: float) -> None: self._record("takeoff", alt_m)
    def hold(self) -> None: self._record("hold")
    def land(self) -> None: self._record("land")
    def disarm(self) -> None: self._record("disarm")
    def kill(self) -> None: self._record("kill")
    def set_controller(self, name: str) -> None: self._record("set_controller", name)
    def shutdown(self) -> None: self._record("shutdown")

    def set_sim_fans(self, on: bool) -> None:
        self.fans_on = bool(on)
        self._record("set_sim_fans", bool(on))


def _link(t: float, lost: bool = False) -> LinkSummary:
    return LinkSummary(
        connected=not lost, link_lost=lost,
        heartbeat_age_s=4.2 if lost else 0.3 + 0.1 * (int(t * 10) % 5),
        rx_rates_hz={"HEARTBEAT": 1.0, "LOCAL_POSITION_NED": 50.0, "ATTITUDE_QUATERNION": 50.0,
                     "SYS_STATUS": 1.0, "EXTENDED_SYS_STATE": 5.0, "TIMESYNC": 1.0},
        loss_pct=0.4, delay_ms=40.3, tx_rate_hz=50.0)


def sample_flight(n: int = 150, dt_s: float = 0.2, wind_n_ms: float = 4.0,
                  link_lost_after: int | None = None) -> list[StationSnapshot]:
    """A deterministic hover at 2 m in a fan wind from the north: ``n`` snapshots ``dt_s`` apart.

    The position error decays after the fans start (t = 5 s); the estimate F̂_d converges to the
    drag of the wind. From index ``link_lost_after`` on, the link is reported lost.
    """
    snaps = []
    events: list[Event] = [Event(0.0, 6, "gcs", "connected to vehicle 1"),
                           Event(0.5, 6, "vehicle", "Armed by external command"),
                           Event(1.0, 5, "gcs", "OFFBOARD engaged")]
    for i in range(n):
        t = i * dt_s
        wind_on = t >= 5.0
        tau = max(0.0, t - 5.0)
        err_n = (0.12 * math.exp(-tau / 2.0) * math.cos(1.3 * tau)) if wind_on else 0.01 * math.sin(t)
        err_e = 0.02 * math.sin(0.7 * t)
        err_d = -0.015 * math.cos(0.9 * t)
        fd_n = (1.6 * (1 - math.exp(-tau / 1.2))) if wind_on else 0.0
        sp = (0.0, 0.0, -2.0)
        pos = (sp[0] + err_n, sp[1] + err_e, sp[2] + err_d)
        if wind_on and not any("fans ON" in e.text for e in events):
            events.append(Event(t, 4, "gcs", f"sim fans ON (north wind {wind_n_ms:.1f} m/s)"))
        if link_lost_after is not None and i == link_lost_after:
            events.append(Event(t, 2, "gcs", "LINK LOST: no heartbeat for 3.0 s — controller frozen"))
        lost = link_lost_after is not None and i >= link_lost_after
        snaps.append(StationSnapshot(
            t=t, session_state="HOLDING",
            link=_link(t, lost),
            vehicle=VehicleSummary(armed=True, flight_mode="OFFBOARD", landed_state="IN_AIR",
                                   system_status="ACTIVE", failsafe=False, ready_to_arm=True,
                                   not_ready_reasons=(), battery_v=15.9 - 0.002 * i,
                                   battery_pct=82.0 - 0.05 * i, flight_time_s=t),
            motion=MotionSummary(position_ned=pos, velocity_ned=(0.05 * err_n, 0.0, 0.0),
                                 attitude_rpy_deg=(0.4, -3.1 if wind_on else -0.2, 0.0),
                                 setpoint_position_ned=sp,
                                 setpoint_attitude_rpy_deg=(0.3, -3.0 if wind_on else -0.1, 0.0),
                                 setpoint_thrust=0.52),
            controller=ControllerSummary(name="pi_eso",
                                         key_gains={"kp_xy": 2.25, "ki_xy": 0.6, "kp_z": 4.0,
                                                    "ki_z": 1.0, "eso_bw": 8.0},
                                         force_ned_N=(-fd_n, 0.0, -14.7),
                                         disturbance_force_ned_N=(fd_n, 0.02, -0.05),
                                         disturbance_torque_frd_Nm=(0.0, 0.011, 0.0)),
            events=tuple(events[-20:]),
            tlog_path="/tmp/flights/2026-12-13_hover.tlog",
            sim_wind_ned=(wind_n_ms if wind_on else 0.0, 0.0, 0.0),
            sim_fans_on=wind_on,
            loop_jitter_p99_ms=0.84))
    return snaps


def preflight_snapshot(t: float = 0.5) -> StationSnapshot:
    """On the ground, disarmed, not ready (reasons listed) — for the readiness display."""
    base = sample_flight(1)[0]
    return replace(
        base, t=t, session_state="PREFLIGHT",
        vehicle=VehicleSummary(armed=False, flight_mode="HOLD", landed_state="ON_GROUND",
                               system_status="STANDBY", failsafe=False, ready_to_arm=False,
                               not_ready_reasons=("no valid position estimate", "battery low"),
                               battery_v=14.1, battery_pct=12.0),
        tlog_path=None, sim_wind_ned=None, sim_fans_on=None)


def main() -> int:
    """Preview the layout on sample telemetry (no vehicle involved)."""
    from .app import DashboardApp

    app = DashboardApp(ReplayHandle(sample_flight()), refresh_hz=10.0)
    app.run()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
