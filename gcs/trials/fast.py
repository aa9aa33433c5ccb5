"""Fast mode: the simulated vehicle and the ground station lock-step in ONE process on simulated time.

Nothing is simplified relative to a real flight: the sim runtime (physics, PX4-like commander and
MAVLink endpoint) and the :class:`gcs.station.GroundStation` (link, offboard session, controller,
setpoint builder) exchange the same MAVLink 2 bytes through a :class:`plant_sim.link.MemoryPipe` whose
:class:`~plant_sim.link.LinkImpairment` applies the trial's delay/jitter/loss on the simulated clock.
The station takes off, holds the hover point (or follows the trial's step/spiral reference) and is
scored on the sim's ground truth. Each tick: the sim runs up to the tick time, then the station ticks
once (50 Hz), then one row of truth + station record is stored.
"""

from __future__ import annotations

import math
import time

from gcs.trials.config import (ControllerEntry, DisturbanceConfig, ReferenceConfig, TrialConfig,
                               nominal_vehicle_params, vehicle_params)
from gcs.trials.metrics import CrashLimits, score
from gcs.trials.recorder import Recorder
from gcs.trials.report import RunResult

STATION_RATE_HZ = 50.0


class TrialPath:
    """The trial's reference as a path the offboard session can sample: (pos, vel, acc) at t, NED SI."""

    def __init__(self, reference: ReferenceConfig) -> None:
        self.reference = reference
        self.t_end = math.inf

    def sample(self, t: float):
        return self.reference.at(t)


def follow_path(session, path: TrialPath) -> None:
    """Make the session's hold reference follow ``path`` (step or spiral trials).

    Uses the session's public ``follow()`` when it has one; otherwise it replaces the hold segment the
    session samples in HOVER (``_segment``), which has the same ``sample(t) -> (p, v, a)`` shape.
    """
    follow = getattr(session, "follow", None)
    if callable(follow):
        follow(path)
    else:
        session._segment = path


def link_impairments(cfg: TrialConfig, seed: int):
    """(uplink, downlink) LinkImpairment for a run; each direction gets its own derived seed."""
    from plant_sim.link import LinkImpairment

    up = LinkImpairment(cfg.link.uplink_delay_s, cfg.link.jitter_s, cfg.link.loss, seed=2 * seed + 1)
    down = LinkImpairment(cfg.link.downlink_delay_s, cfg.link.jitter_s, cfg.link.loss, seed=2 * seed + 2)
    return up, down


def attitude_eso_for(cfg: TrialConfig, entry: ControllerEntry) -> bool:
    return cfg.attitude_eso if entry.attitude_eso is None else bool(entry.attitude_eso)


def crash_limits(cfg: TrialConfig) -> CrashLimits:
    return CrashLimits(cfg.metrics.airborne_after_s, cfg.metrics.flyaway_m, cfg.metrics.crash_tilt_deg)


def session_config_for(cfg: TrialConfig):
    from gcs.offboard import SessionConfig

    start = cfg.reference.start_ned
    return SessionConfig(hover_point_ned=(start[0], start[1], start[2]))


def build_sim(cfg: TrialConfig, entry: ControllerEntry, seed: int, transport):
    """The in-process simulated PX4 vehicle on ``transport`` (its API link): (runtime, vehicle)."""
    from plant_sim.runtime import SimRuntime
    from plant_sim.vehicle import SimVehicle
    from plant_sim.wind import load_wind

    params = vehicle_params(cfg)
    wind = load_wind(cfg.wind_section(), seed) if cfg.wind else None
    vehicle = SimVehicle(params, wind=wind, seed=seed, attitude_eso=attitude_eso_for(cfg, entry))
    start = cfg.reference.start_ned
    vehicle.reset(position_ned=(start[0], start[1], 0.0), yaw=cfg.reference.yaw_rad)
    apply_disturbance(vehicle, cfg.disturbance, 0.0)
    runtime = SimRuntime.build(vehicle, {"api": transport})
    return runtime, vehicle


def apply_disturbance(vehicle, dist: DisturbanceConfig, t: float) -> None:
    """Set the injected force/torque of seeds 002/004 for the coming tick (held over it, 50 Hz)."""
    if not dist.active:
        return
    force, torque = dist.at(t)
    vehicle.set_external_disturbance(force, torque)


def run_fast(cfg: TrialConfig, entry: ControllerEntry, seed: int, tlog_path: str | None = None) -> RunResult:
    """Fly one run in lock-step and score it; never raises for a crash (``crashed`` says so)."""
    from gcs.link.tlog import TIME_BASE_SIMULATED
    from gcs.offboard import HOVER
    from gcs.station import GroundStation
    from plant_sim.link import MemoryPipe

    wall0 = time.perf_counter()
    sim: list = []

    def clock() -> float:  # the one simulated clock: the vehicle's time (pipe, sim, station)
        return sim[0].t if sim else 0.0

    up, down = link_impairments(cfg, seed)
    gcs_end, vehicle_end = MemoryPipe.pair(clock, up, down)
    runtime, vehicle = build_sim(cfg, entry, seed, vehicle_end)
    sim.append(vehicle)
    station = GroundStation(gcs_end, clock, entry.name, nominal_vehicle_params(cfg),
                            tlog_path=tlog_path, tlog_time_base=TIME_BASE_SIMULATED if tlog_path else None,
                            session_config=session_config_for(cfg),
                            controller_overrides=dict(entry.overrides) or None, rate_hz=STATION_RATE_HZ,
                            uplink_delay_s=cfg.link.uplink_delay_s)
    altitude = -cfg.reference.start_ned[2]
    station.takeoff(altitude)

    dt = 1.0 / STATION_RATE_HZ
    n_ticks = int(round(cfg.duration_s * STATION_RATE_HZ))
    rec = Recorder(n_ticks + 1)
    path = TrialPath(cfg.reference) if cfg.reference.kind != "hover" else None
    path_installed = False
    limits = crash_limits(cfg)
    abort_m = 3.0 * limits.flyaway_m
    dist = cfg.disturbance
    eso = attitude_eso_for(cfg, entry)
    t = 0.0
    sim_end = 0.0
    lost = False
    landing: str | None = None
    not_ready: str | None = None
    checked_ready = False
    try:
        for k in range(1, n_ticks + 1):
            t = k * dt
            runtime.run_until(t)
            apply_disturbance(vehicle, dist, t)
            step = station.tick()
            if path is not None and not path_installed and station.session.state == HOVER:
                follow_path(station.session, path)
                path_installed = True
            if not checked_ready and t >= cfg.takeoff_s:   # once, at the first tick past takeoff_s
                checked_ready = True
                if station.session.state != HOVER:
                    not_ready = f"session not holding the start point at takeoff_s = {cfg.takeoff_s:g} s " \
                                f"(state {station.session.state})"
            st = vehicle.state
            tr = vehicle.truth
            ref_p = cfg.reference.at(t)[0]
            torque_est = vehicle.eso_torque_estimate_frd_Nm if eso else None
            rec.add(t, st.position_ned, ref_p, st.q_wxyz, st.rotor_thrust_N, st.landed,
                    tr.force_dist_ned_N, step.disturbance_force_ned, tr.torque_dist_frd_Nm, torque_est,
                    step.u_T, step.position_ned, tr.wind_ned)
            p = st.position_ned
            if not (math.isfinite(p[0]) and math.isfinite(p[1]) and math.isfinite(p[2])) or (
                    t > limits.airborne_after_s and math.dist(p, ref_p) > abort_m):
                lost = True
                break  # lost: the rest of the run cannot change the verdict
        sim_end = t
        if cfg.land_at_end and not lost:
            landing = land_and_disarm(station, runtime, t, dt)
    finally:
        station.close()
        close = getattr(runtime, "close", None)
        if close:
            close()
    record = rec.record()
    metrics, crash = score(record, cfg.metrics.window_s, nominal_vehicle_params(cfg).mass_kg, limits,
                           cfg.metrics.quiet_window_s)
    crash = crash or not_ready
    wall = time.perf_counter() - wall0
    return RunResult(controller=entry.name, label=entry.label, seed=seed, crashed=crash is not None,
                     sim_s=float(sim_end), wall_s=wall, metrics=metrics, crash_reason=crash, tlog_path=tlog_path,
                     record=record, extra={"mode": "fast", "attitude_eso": eso, "landing": landing,
                                           "final_session_state": station.session.state,
                                           "sim_total_s": float(vehicle.t)})


LAND_TIMEOUT_S = 20.0


def land_and_disarm(station, runtime, t: float, dt: float) -> str:
    """After the scored part: land like a real flight (GCS descent, touchdown, disarm); returns the
    outcome ("landed and disarmed in X s" or what state the session was left in). Not scored."""
    from gcs.offboard import LANDED

    station.land()
    t_start = t
    while t - t_start < LAND_TIMEOUT_S:
        t += dt
        runtime.run_until(t)
        station.tick()
        if station.session.state == LANDED:
            return f"landed and disarmed in {t - t_start:.1f} s"
    return f"not landed after {LAND_TIMEOUT_S:g} s (session {station.session.state})"
