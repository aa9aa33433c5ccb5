"""The ground station: one object ticked at 50 Hz by ``gcs fly``, the dashboard and the trial runners.

``GroundStation.tick()`` is one control period:

1. take pilot/dashboard requests queued since the last tick (thread-safe),
2. drain the transport → :class:`gcs.link.state.VehicleState` (``GcsLink.poll``), heartbeat,
   TIMESYNC and command retries (``GcsLink.service``),
3. advance the :class:`gcs.offboard.OffboardSession`,
4. the control step: latest state → ``controller.update`` → u_T (seed 003 eq. 6: u_T = u_t + u_d)
   → ``gcs.control.setpoint`` → SET_ATTITUDE_TARGET (or SET_POSITION_TARGET_LOCAL_NED for the
   ``px4_onboard`` controller) → send.

It is driven by a clock callable (``time.monotonic`` in real time, the simulated clock in fast
mode) and never sleeps or blocks, so a lock-step runner can call ``tick()`` as fast as it likes.

Measurement-synchronous control (the loop of a mocap-driven ground station): the runners call
``tick()`` when a new position sample has arrived (:meth:`GroundStation.poll_input` says so), and
otherwise on a watchdog (1.5 periods after the last step, then every period) so that the session
(heartbeats, commands, arming, failsafes) runs without telemetry too. The controller is updated
only on a tick that has a new position sample; a tick without one (the watchdog) re-sends the last
setpoint, so a controller never integrates the same measurement twice. The position age at each
control step (step time − the sample's time, :meth:`GroundStation.pose_age_ms`) is recorded.
Frames/units: NED world, FRD body, quaternions (w, x, y, z) body → NED, SI.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gcs import snapshot as snap
from gcs.control.base import Measurement, Reference
from gcs.control.vehicle_model import VehicleModel
from gcs.link.commands import MAV_CMD_REQUEST_MESSAGE, MAV_CMD_SET_MESSAGE_INTERVAL
from gcs.link.connection import GcsLink
from gcs.link.tlog import TIME_BASE_SIMULATED, TIME_BASE_WALL, TlogWriter
from gcs.offboard import AIRBORNE_STATES, CONTROL_STATES, OffboardSession, ReferencePoint, SessionConfig

from quadcommon.geometry import Vec3


@dataclass(slots=True)
class StepRecord:
    """One control tick for the trial runners (station clock s, NED m, N, normalized thrust)."""

    t: float
    session_state: str
    position_ned: Vec3 | None          # measured (latest LOCAL_POSITION_NED)
    velocity_ned: Vec3 | None
    reference_ned: Vec3 | None         # the reference position tracked
    u_T: Vec3 | None                   # commanded world force (seed 003 eq. 6)
    u_d: Vec3 | None                   # disturbance compensation, −F̂_d
    disturbance_force_ned: Vec3 | None  # F̂_d
    setpoint_q_wxyz: tuple[float, float, float, float] | None
    setpoint_thrust: float | None      # normalized 0..1 as sent
    output: str                        # what was sent: "none", "idle", "control", "last"
    trigger: str = "pose"              # why the step ran: "pose" (a new position sample) or "watchdog"
    pose_age_s: float | None = None    # step time − the pose's sample time (see GroundStation.pose_age_ms)


def _vec(v) -> Vec3 | None:
    if v is None:
        return None
    return (float(v[0]), float(v[1]), float(v[2]))


def _percentiles_ms(values) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    import numpy as np

    a = np.fromiter(values, float) * 1000.0
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def _level_q(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


def _rpy_deg(q) -> Vec3 | None:
    if q is None:
        return None
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (math.degrees(roll), math.degrees(pitch), math.degrees(yaw))


class GroundStation:
    """Link + offboard session + position controller, stepped by :meth:`tick` at ``rate_hz``.

    Parameters: ``transport`` (bytes in/out), ``clock`` (seconds), ``controller_name`` (a name of
    ``gcs.control.registry.CONTROLLER_NAMES``), ``vehicle`` (``gcs.control.vehicle_model.VehicleModel``:
    mass, thrust curve, autopilot gains — the model the GCS knows, seed 003 Assumptions 1 & 2; kept as
    :attr:`vehicle_model`). Keyword options:
    ``tlog_path`` (+ ``tlog_time_base`` "unix_wall_us" or "simulated_us"), ``session_config``,
    ``controller_config`` (TOML path) / ``controller_overrides``, ``sysid``/``compid``,
    ``on_step`` (called with a :class:`StepRecord` every tick), ``simctl`` (the sim's side-channel
    client, optional), ``uplink_delay_s`` (the known station → vehicle delay, s, e.g. a trial's link;
    None: measured, the TIMESYNC round trip = uplink + downlink, see ``_make_controller``) for the
    observers' input model, which also takes the actuator response from ``vehicle``.
    """

    def __init__(self, transport, clock: Callable[[], float], controller_name: str, vehicle: VehicleModel, *,
                 tlog_path: str | Path | None = None, tlog_time_base: str | None = None,
                 session_config: SessionConfig | None = None, controller_config: str | Path | None = None,
                 controller_overrides: dict | None = None, sysid: int = 245, compid: int = 190,
                 rate_hz: float = 50.0, on_step: Callable[[StepRecord], None] | None = None,
                 simctl=None, event_history: int = 200, max_tilt_deg: float = 45.0,
                 uplink_delay_s: float | None = None) -> None:
        from gcs.control import registry

        self.clock = clock
        self.vehicle_model = vehicle
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.on_step = on_step
        self.simctl = simctl
        from gcs.control.setpoint import SetpointBuilder
        from gcs.control.thrust_model import CurveThrustModel, make_thrust_model

        self._registry = registry
        # the model the GCS knows (Assumptions 1 & 2): mass + thrust curve P_V with battery voltage
        self.thrust_model = make_thrust_model(vehicle.mass_kg, vehicle)
        self._learns_hover_thrust = not isinstance(self.thrust_model, CurveThrustModel)
        self.setpoint_builder = SetpointBuilder(vehicle.mass_kg, self.thrust_model,
                                                max_tilt_deg=max_tilt_deg)
        self._controller_config = controller_config
        self._controller_overrides = controller_overrides
        self._uplink_delay_s = uplink_delay_s
        self.controller = self._make_controller(controller_name)  # raises ConfigError on a bad name/config
        self.controller_name = controller_name
        self.tlog_path = Path(tlog_path) if tlog_path is not None else None
        tlog = None
        if self.tlog_path is not None:
            base = tlog_time_base or TIME_BASE_WALL
            simulated = base == TIME_BASE_SIMULATED
            # fast runs batch one tick's records into one write; real time writes every frame at once
            tlog = TlogWriter(self.tlog_path, time_source=clock if simulated else None, time_base=base,
                              batch=simulated)
        self.link = GcsLink(transport, clock, sysid=sysid, compid=compid, tlog=tlog)
        from gcs.flood import FloodGuard   # bounded per-step work under a flood (coalesce, drop, count)

        self.flood_guard = FloodGuard(transport, clock, target_system=self.link.target_system)
        self.link.transport = self.flood_guard
        from gcs.linkquality import LinkQuality

        self.link_quality_monitor = LinkQuality(self.dt)
        self._link_warned: set[str] = set()
        self.events: deque[snap.Event] = deque(maxlen=event_history)
        self.session = OffboardSession(self.link, self, session_config, on_event=self._gcs_event)
        self.link.message_hooks.append(self._on_message)
        self.link.on_trust_event.append(self._gcs_event)                   # lock, spoofed frames, faults
        self.link.on_trust_fault.append(lambda text: self.session.hold())   # a second vehicle: Hold
        self._install_plausibility()
        self._lock = threading.RLock()
        self._requests: deque[tuple[str, tuple]] = deque()
        self.last_output = None            # the controller's last ControlOutput
        self.last_setpoint = None          # the last gcs.control.setpoint.AttitudeSetpoint
        self.last_step: StepRecord | None = None
        self._last_setpoint: tuple | None = None  # ("att", q, thrust) or ("pos", ref)
        self._last_control_t: float | None = None
        self._frozen = False
        self.ticks = 0
        self.loop_jitter_p99_ms: float | None = None
        self.shutting_down = False
        self.closed = False
        # measurement-synchronous control: update the controller only on a new position sample
        self.pose_sync = True
        self._pose_used_stamp: float | None = None   # receive stamp of the pose the last step used
        self._vehicle_clock_offset_s = math.inf      # min(receive − sample time): vehicle → station clock
        self._offset_n = 0                           # samples behind the offset estimate (since boot)
        # the offset's window (min, start); set by the first sample (OFFSET_SAMPLES ≥ 1), the
        # values here are never read (+inf: no window, nothing due)
        self._offset_window_min = math.inf
        self._offset_window_start = math.inf
        self.vehicle_clock_offset_s: float | None = None  # set when the offset is known exactly
        self._last_boot_ms: int | None = None
        self.pose_ages_s: deque[float] = deque(maxlen=3000)    # per control step: step − sample time
        self.pose_waits_s: deque[float] = deque(maxlen=3000)   # per control step: step − receive time
        self.pose_steps = 0
        self.watchdog_steps = 0
        self._pose_age_s: float | None = None
        self._meas_t: float | None = None            # sample time of the latest pose, station clock
        self.sent_at: float | None = None            # clock when the last step's setpoint left
        self.runner = None                 # set by gcs.realtime.RealtimeRunner
        # once the vehicle is seen, ask for the streams the loop needs, one command at a time
        # (ACKs match by command id only), as MAVSDK does on connect; a real PX4 may not send them
        # at these rates on its own
        self._stream_requests: deque[tuple[int, tuple[float, ...]]] = deque(
            [(MAV_CMD_SET_MESSAGE_INTERVAL, (32.0, 1e6 / self.rate_hz)),   # LOCAL_POSITION_NED at the loop rate
             (MAV_CMD_SET_MESSAGE_INTERVAL, (31.0, 1e6 / self.rate_hz)),   # ATTITUDE_QUATERNION
             (MAV_CMD_SET_MESSAGE_INTERVAL, (245.0, 1e6)),                 # EXTENDED_SYS_STATE 1 Hz
             (MAV_CMD_REQUEST_MESSAGE, (242.0,))])                         # HOME_POSITION once
        self._stream_request_handle = None
        self._sim_wind: Vec3 | None = None
        self._sim_fans: bool | None = None
        # direct motion capture (gcs.mocap; attach_mocap): the pose trigger and position source
        self.mocap = None
        self.mocap_timeout_s = 0.2
        self.mocap_forward = True
        self._mocap_pose = None            # latest gcs.mocap.MocapPose
        self._mocap_lost = False
        self.mocap_poses = 0
        self.ev_forwarded = 0

    # ---- controller --------------------------------------------------------------------------
    def _make_controller(self, name: str):
        kwargs = {}
        if self._controller_config is not None:
            kwargs["config"] = self._controller_config
        if self._controller_overrides:
            kwargs["overrides"] = self._controller_overrides
        # the observers' input model: the known uplink delay, else the link's measured delay (the link
        # exists by the first control step; the model reads None until then), commands stamped with
        # the station clock, the actuator response from the vehicle file. Measured: the TIMESYNC
        # round trip, not its half: a measurement is stamped on arrival (station clock), so a
        # command shows in it after uplink + downlink, whatever the split (the sim's link is 40/0 ms);
        # the least of the recent round trips: on a loaded host a probe waits, the path does not
        delay = self._uplink_delay_s
        if delay is None:
            delay = lambda: self.link.stats.rtt_min_s  # noqa: E731
        return self._registry.make_controller(name, self.vehicle_model.mass_kg, dt=1.0 / self.rate_hz,
                                              hover_thrust_fn=self.thrust_model.hover_norm,
                                              vehicle=self.vehicle_model, uplink_delay=delay,
                                              clock=self.clock, **kwargs)

    @property
    def controller_kind(self) -> str:
        return self.controller.kind   # every controller is a gcs.control.base.PositionController

    def measurement(self):
        """The controller's view of the vehicle now (gcs.control.base.Measurement), or None.

        With a mocap attached: position and attitude are the latest mocap pose (the loop closes on
        it directly, as seed 003's rig does); velocity is PX4's (LOCAL_POSITION_NED, EKF2 fusing the
        forwarded poses with its IMU)."""
        st = self.link.state
        if st.position_ned is None or st.velocity_ned is None:
            return None
        pose = self._mocap_pose if self.mocap is not None else None
        if pose is not None:
            t = self._meas_t if self._meas_t is not None else self.link.now
            return Measurement(t=t, position_ned=pose.position_ned, velocity_ned=st.velocity_ned,
                               q_wxyz=pose.q_wxyz,
                               battery_v=st.battery_v if st.battery_v is not None else math.nan)
        # the measurement's time is its sample time (on the station clock) once known: the vehicle's
        # exact 20 ms grid, whatever the arrival jitter
        t = self._meas_t if self._meas_t is not None else self.link.now
        return Measurement(t=t, position_ned=st.position_ned, velocity_ned=st.velocity_ned,
                           q_wxyz=st.q_wxyz or (1.0, 0.0, 0.0, 0.0),
                           battery_v=st.battery_v if st.battery_v is not None else math.nan)

    # ControlHooks (called by the session)
    def freeze_controller(self, frozen: bool) -> None:
        self._frozen = frozen
        self.controller.freeze(frozen)

    def reset_controller(self, keep_output: bool) -> None:
        meas = self.measurement()
        if meas is None:
            return
        self.controller.reset(meas, previous_output=self.last_output if keep_output else None)
        self._last_control_t = None

    def _switch_controller(self, name: str) -> None:
        new = self._make_controller(name)
        meas = self.measurement()
        if meas is not None:
            new.reset(meas, previous_output=self.last_output)  # bumpless: the new law starts from the old output
        if self._frozen:
            new.freeze(True)
        self.controller = new
        self.controller_name = name
        self._gcs_event(5, f"controller switched to {name}")

    # ---- telemetry plausibility (gcs.plausibility) ---------------------------------------------
    def _install_plausibility(self) -> None:
        """Every LOCAL_POSITION_NED passes :class:`gcs.plausibility.TelemetryPlausibility` before it
        enters the vehicle state; an implausible one is dropped and raises a telemetry fault."""
        from gcs.plausibility import TelemetryPlausibility

        self.plausibility = TelemetryPlausibility()
        self.telemetry_faults = 0
        self._fault_pending: str | None = None
        self._fault_event_at = -math.inf
        state = self.link.state
        store = state.set_local_position
        check = self.plausibility.check
        isfinite = math.isfinite

        def set_local_position(now, time_boot_ms, x, y, z, vx, vy, vz):
            if isfinite(x + y + z + vx + vy + vz):   # non-finite: the state rejects (and counts) it
                reason = check(now, time_boot_ms, (x, y, z), (vx, vy, vz))
                if reason is not None:
                    state.rejected += 1
                    self.telemetry_faults += 1
                    if self._fault_pending is None:
                        self._fault_pending = reason
                    return False
            return store(now, time_boot_ms, x, y, z, vx, vy, vz)

        state.set_local_position = set_local_position

    def _handle_telemetry_fault(self, now: float) -> None:
        reason, self._fault_pending = self._fault_pending, None
        if now - self._fault_event_at >= 1.0:   # loud, but one event a second under a stream of them
            self._fault_event_at = now
            self._gcs_event(2, f"TELEMETRY FAULT: {reason} (sample rejected; {self.telemetry_faults} so far)")
        self.session.telemetry_fault(now, reason)

    # ---- events ------------------------------------------------------------------------------
    def _gcs_event(self, severity: int, text: str) -> None:
        self.events.append(snap.Event(self.clock(), severity, "gcs", text))

    def _on_message(self, msg, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "TIMESYNC":
            if msg.tc1 != 0:   # the answer to our probe: ts1 is our send time (ns)
                self.link_quality_monitor.on_timesync_rtt((int(now * 1e9) - msg.ts1) * 1e-9)
            return
        if mtype == "STATUSTEXT":
            st = self.link.state.statustexts
            if st:
                self.events.append(snap.Event(now, st[-1].severity, "vehicle", st[-1].text))

    # ---- thread-safe requests (dashboard keys, scripts) ---------------------------------------
    def _request(self, what: str, *args) -> None:
        self._requests.append((what, args))  # deque.append is atomic; drained at the next tick

    def arm(self) -> None:
        self._request("arm")

    def takeoff(self, alt_m: float | None = None) -> None:
        self._request("takeoff", alt_m)

    def hold(self) -> None:
        self._request("hold")

    def land(self) -> None:
        self._request("land")

    def disarm(self) -> None:
        self._request("disarm")

    def kill(self) -> None:
        """Forced disarm: acted on immediately (not at the next tick)."""
        with self._lock:
            self.session.kill()

    def set_controller(self, name: str) -> None:
        """Switch the position controller in flight, bumplessly (unknown name → ValueError)."""
        if name not in self._registry.CONTROLLER_NAMES:
            raise ValueError(f"unknown controller {name!r} (known: {', '.join(self._registry.CONTROLLER_NAMES)})")
        self._request("controller", name)

    def cycle_controller(self) -> str:
        names = [n for n in self._registry.CONTROLLER_NAMES if n != "px4_onboard"]
        i = names.index(self.controller_name) if self.controller_name in names else -1
        name = names[(i + 1) % len(names)]
        self.set_controller(name)
        return name

    def toggle_fans(self) -> bool | None:
        """Toggle the bundled sim's fans through the side channel; returns the requested state or None."""
        return self.set_fans(not bool(self._sim_fans))

    def fans_state(self) -> str | None:
        """"on", "off", "none" (the sim's wind has no fans), "unknown" (not heard yet), None (no sim)."""
        if self.simctl is None:
            return None
        if getattr(self.simctl, "has_fans", None) is False:
            return "none"
        if self._sim_fans is None:
            return "unknown"
        return "on" if self._sim_fans else "off"

    def set_fans(self, on: bool) -> bool | None:
        """Switch the bundled sim's fans (side channel, non-blocking); None without a sim or when its
        wind has no fans (an event says so)."""
        if self.simctl is not None and getattr(self.simctl, "has_fans", None) is False:
            self._gcs_event(4, "the sim has no fans: its wind has no fan schedule (plant-sim serve --wind FILE)")
            return None
        if self.simctl is None:
            self._gcs_event(4, "no sim side channel: cannot switch fans")
            return None
        with self._lock:
            try:
                self.simctl.set_fans(bool(on))
            except Exception as exc:  # a side-channel problem must not disturb the flight
                self._gcs_event(4, f"fan switch failed: {exc}")
                return None
            self._gcs_event(6, f"sim fans {'on' if on else 'off'} requested")
        return bool(on)

    def _poll_sim_side_channel(self, now: float) -> None:
        try:
            self.simctl.poll(now)
        except Exception:
            return
        self._sim_wind = getattr(self.simctl, "wind_ned", None)
        self._sim_fans = getattr(self.simctl, "fans_on", None)

    def _drain_requests(self) -> None:
        while self._requests:
            what, args = self._requests.popleft()
            try:
                if what == "controller":
                    self._switch_controller(args[0])
                else:
                    getattr(self.session, what)(*args)
            except Exception as exc:
                self._gcs_event(3, f"{what} failed: {exc}")

    # ---- direct motion capture -----------------------------------------------------------------
    def attach_mocap(self, source, forward: bool = True, timeout_s: float = 0.2) -> None:
        """Close the loop on ``source`` (``poll() -> [MocapPose]``, ``fileno()``, e.g.
        :class:`gcs.mocap.natnet.NatNetSource`): each pose triggers a control step; with ``forward``
        it goes on to PX4 as ODOMETRY (external vision); no pose for ``timeout_s`` while airborne is
        a fault and the station commands Hold."""
        self.mocap = source
        self.mocap_forward = bool(forward)
        self.mocap_timeout_s = float(timeout_s)

    def mocap_fileno(self) -> int | None:
        """The mocap's wake-up handle for the real-time runner's ``select`` (None: no mocap)."""
        fileno = getattr(self.mocap, "fileno", None)
        return fileno() if callable(fileno) else None

    def _poll_mocap(self) -> None:
        try:
            poses = self.mocap.poll()
        except Exception as exc:
            self._gcs_event(3, f"mocap read failed: {exc}")
            return
        for pose in poses:
            self._mocap_pose = pose
            self.mocap_poses += 1
            if self.mocap_forward:
                self._forward_external_vision(pose)
        if poses and self._mocap_lost:
            self._mocap_lost = False
            self._gcs_event(5, "mocap back")

    def _forward_external_vision(self, pose) -> None:
        """The pose to PX4 as ODOMETRY, as its external-vision guide asks: frame_id MAV_FRAME_LOCAL_FRD
        (the mocap's heading is not north), child_frame_id MAV_FRAME_BODY_FRD, q body → local,
        velocities and covariances unknown (NaN), estimator type MOCAP; sent on arrival, so at the
        mocap rate. PX4 maps it to vehicle_visual_odometry (EKF2_EV_CTRL)."""
        link = self.link
        nan = math.nan
        mav = link.mav
        try:
            link.send(mav.odometry_encode(
                int(max(pose.t, 0.0) * 1e6), mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD,
                *pose.position_ned, list(pose.q_wxyz), nan, nan, nan, nan, nan, nan,
                [nan] + [0.0] * 20, [nan] + [0.0] * 20, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100))
            self.ev_forwarded += 1
        except Exception as exc:
            self._gcs_event(3, f"external vision forward failed: {exc}")

    def _check_mocap(self, now: float) -> None:
        pose = self._mocap_pose
        age = now - pose.received if pose is not None else math.inf
        if age <= self.mocap_timeout_s or self._mocap_lost:
            return
        if pose is None and self.session.state not in AIRBORNE_STATES:
            return   # not seen yet on the ground: preflight waits (no fault before the first pose)
        self._mocap_lost = True
        self._gcs_event(2, f"MOCAP LOST: no pose for {age * 1e3:.0f} ms; commanding Hold")
        if self.session.state in AIRBORNE_STATES and self.session.state != "HOLD":
            self.session.hold()

    # ---- measurement-synchronous input ---------------------------------------------------------
    def _pose_stamp(self) -> float | None:
        """Receive time of the latest position sample (the trigger of a control step): the latest
        mocap pose when a mocap is attached, else LOCAL_POSITION_NED."""
        if self.mocap is not None:
            pose = self._mocap_pose
            return pose.received if pose is not None else None
        return self.link.state.received_at.get("position")

    def new_pose_available(self) -> bool:
        """True when a position sample arrived that no control step has used yet."""
        stamp = self._pose_stamp()
        return stamp is not None and stamp != self._pose_used_stamp

    def poll_input(self) -> bool:
        """Drain the transport now (non-blocking) and say whether a new position sample arrived.

        The runners call this when the transport became readable; a True answer means "run the
        control step now" (:meth:`tick`)."""
        with self._lock:
            if self.closed:
                return False
            self.link.now = self.clock()
            self.link.poll()
            if self.mocap is not None:
                self._poll_mocap()
            return self.new_pose_available()

    def _take_pose(self, now: float) -> bool:
        """Mark the latest position sample as used by this step; records its age. False: none new."""
        if not self.new_pose_available():
            return False
        st = self.link.state
        stamp = self._pose_stamp()
        self._pose_used_stamp = stamp
        boot_ms = st.position_time_boot_ms
        if self.mocap is not None:   # the mocap's capture time (ms) on the station clock
            boot_ms = int(round(self._mocap_pose.t * 1000.0)) if math.isfinite(self._mocap_pose.t) else None
        if boot_ms is not None:
            sample_t = self._sample_time(stamp, boot_ms)
            self._pose_age_s = now - sample_t
            self.pose_ages_s.append(self._pose_age_s)
            self._meas_t = sample_t
        else:
            self._pose_age_s = now - stamp
            self._meas_t = None
        self.pose_waits_s.append(now - stamp)
        return True

    #: samples used to fix the vehicle → station clock offset; re-fixed when it is off by more than
    #: OFFSET_STEP_S (clock drift of a real autopilot, ~20 ppm) — rarely, so sample times stay on
    #: the vehicle's exact grid
    OFFSET_SAMPLES = 50
    OFFSET_STEP_S = 0.0005
    OFFSET_WINDOW_S = 10.0
    measured_clock_offset_s = property(lambda self: self._vehicle_clock_offset_s, doc="vehicle→station clock, s (inf: no pose)")

    def _sample_time(self, stamp: float, boot_ms: int) -> float:
        """The pose's sample time (its ``time_boot_ms``) on the station clock.

        Offset = the smallest receive − sample difference (the fastest delivery counts as zero
        transit), fixed after :attr:`OFFSET_SAMPLES` samples and moved only in steps of more than
        :attr:`OFFSET_STEP_S`, so consecutive sample times keep the vehicle's exact spacing (20 ms):
        the controllers' delay models count whole samples, never flicker with arrival jitter."""
        if self._last_boot_ms is not None and boot_ms < self._last_boot_ms:   # the vehicle rebooted
            self._vehicle_clock_offset_s = math.inf
            self._offset_n = 0
        self._last_boot_ms = boot_ms
        sample_t = 1e-3 * boot_ms
        if self.vehicle_clock_offset_s is not None:   # known (fast mode: one simulated clock)
            self._vehicle_clock_offset_s = self.vehicle_clock_offset_s
            return sample_t + self._vehicle_clock_offset_s
        d = stamp - sample_t
        off = self._vehicle_clock_offset_s
        n = self._offset_n = self._offset_n + 1
        if n <= self.OFFSET_SAMPLES or d < off - self.OFFSET_STEP_S:
            self._vehicle_clock_offset_s = min(off, d) if n <= self.OFFSET_SAMPLES else d
            self._offset_window_min = d
            self._offset_window_start = stamp
        else:
            wmin = min(self._offset_window_min, d)
            self._offset_window_min = wmin
            if stamp - self._offset_window_start >= self.OFFSET_WINDOW_S:
                if wmin > off + self.OFFSET_STEP_S:   # the vehicle's clock runs slow against ours
                    self._vehicle_clock_offset_s = wmin
                self._offset_window_min = math.inf
                self._offset_window_start = stamp
        return sample_t + self._vehicle_clock_offset_s

    def pose_age_ms(self) -> tuple[float | None, float | None]:
        """(p50, p99) of the position age at the control steps, ms, over the recent steps.

        Age = step time − the sample's time (LOCAL_POSITION_NED ``time_boot_ms``), mapped onto the
        station clock by :attr:`vehicle_clock_offset_s` when it is known (fast mode: 0, one clock),
        else by the smallest receive − sample difference seen (real time: the fastest delivery
        counts as zero transit, about 0.1 ms on loopback UDP; ``time_boot_ms`` has 1 ms resolution,
        exact for the bundled sim whose telemetry leaves on a 1 ms grid)."""
        return _percentiles_ms(self.pose_ages_s)

    def pose_wait_ms(self) -> tuple[float | None, float | None]:
        """(p50, p99) of receive → control step, ms (exact: one clock)."""
        return _percentiles_ms(self.pose_waits_s)

    # ---- the tick ----------------------------------------------------------------------------
    def tick(self) -> StepRecord:
        """One control period (see module docstring); returns (and stores) the step record."""
        with self._lock:
            if self.closed:
                raise RuntimeError("station is shut down")
            now = self.link.now = self.clock()
            self._drain_requests()
            self.link.poll()
            if self.mocap is not None:
                self._poll_mocap()
                self._check_mocap(now)
            self.link.service(now)
            if self._stream_requests and self.link.state.has("heartbeat"):
                self._request_streams()
            if self._fault_pending is not None:
                self._handle_telemetry_fault(now)
            self.session.update(now)
            self._pose_age_s = None
            fresh = self._take_pose(now)
            if fresh:
                self.pose_steps += 1
            else:
                self.watchdog_steps += 1
            record = self._control_step(now, fresh)
            self.link_quality_monitor.on_step(now, record.output == "control", fresh, record.pose_age_s)
            if self.ticks % 50 == 0:
                self._warn_link(now)
            self.sent_at = self.clock()   # the setpoint has left (the runner's latency measurement)
            if self.simctl is not None:
                self._poll_sim_side_channel(now)
            tlog = self.link.tlog
            if tlog is not None and tlog.batch:
                tlog.flush()
            self.ticks += 1
            self.last_step = record
        if self.on_step is not None:
            self.on_step(record)
        return record

    def _control_step(self, now: float, fresh: bool = True) -> StepRecord:
        session = self.session
        out = session.output
        st = self.link.state
        ref = session.reference
        q_sp = thrust_sp = None
        if out == "idle":
            q_sp, thrust_sp = _level_q(st.yaw if st.q_wxyz is not None else 0.0), session.config.idle_thrust
            self.link.send_attitude_target(q_sp, thrust_sp)
            self._last_setpoint = ("att", q_sp, thrust_sp)
        elif out == "control" and ref is not None:
            if self.controller_kind == "onboard_position":
                self.link.send_position_target(ref.position_ned, ref.velocity_ned, ref.accel_ned, ref.yaw)
                self._last_setpoint = ("pos", ref)
                self.last_output = None
            elif not fresh and self.pose_sync and self._last_setpoint is not None \
                    and self._last_setpoint[0] == "att":
                # watchdog step: no new position sample, so no controller update (it would
                # integrate the same measurement twice); keep the setpoint stream alive
                _, q_sp, thrust_sp = self._last_setpoint
                self.link.send_attitude_target(q_sp, thrust_sp)
            else:
                q_sp, thrust_sp = self._attitude_control(now, ref)
                if q_sp is not None:
                    self.link.send_attitude_target(q_sp, thrust_sp)
                    self._last_setpoint = ("att", q_sp, thrust_sp)
        elif out == "last" and self._last_setpoint is not None:
            if self._last_setpoint[0] == "att":
                _, q_sp, thrust_sp = self._last_setpoint
                self.link.send_attitude_target(q_sp, thrust_sp)
            else:
                r = self._last_setpoint[1]
                self.link.send_position_target(r.position_ned, r.velocity_ned, r.accel_ned, r.yaw)
        if out != "control":
            self._last_control_t = None
        lo = self.last_output if out in ("control", "last") else None
        return StepRecord(
            t=now, session_state=session.state, position_ned=st.position_ned, velocity_ned=st.velocity_ned,
            reference_ned=ref.position_ned if ref is not None else None,
            u_T=_vec(lo.force_ned) if lo is not None else None,
            u_d=_vec(lo.u_d) if lo is not None else None,
            disturbance_force_ned=_vec(lo.disturbance_force_ned) if lo is not None else None,
            setpoint_q_wxyz=q_sp, setpoint_thrust=thrust_sp, output=out,
            trigger="pose" if fresh else "watchdog", pose_age_s=self._pose_age_s if fresh else None)

    def _attitude_control(self, now: float, ref: ReferencePoint):
        meas = self.measurement()
        if meas is None:
            return None, None
        dt = self.dt
        if self._last_control_t is not None:
            # the interval between the samples (their sample times: exact 20 ms, 40 ms after a lost
            # sample), not between the arrivals
            measured = meas.t - self._last_control_t
            if abs(measured - self.dt) > 0.2 * self.dt:  # a lost sample / late tick: the real interval
                dt = min(max(measured, 0.25 * self.dt), 4.0 * self.dt)
            # else the nominal period: float noise in the clock must not look like a new dt to the
            # controllers (their discretizations are cached per dt)
        self._last_control_t = meas.t
        reference = Reference(position_ned=ref.position_ned, velocity_ned=ref.velocity_ned,
                              accel_ned=ref.accel_ned, yaw=ref.yaw)
        set_vehicle_limits = getattr(self.controller, "set_vehicle_limits", None)
        if set_vehicle_limits is not None:
            # the force-space limits the setpoint will apply (thrust range at this battery voltage): the
            # controller's own output, its observers' input and its anti-windup then agree with what is sent
            set_vehicle_limits(self.setpoint_builder.limits(meas.battery_v))
        output = self.controller.update(meas, reference, dt)
        self.last_output = output
        q, thrust = self._setpoint(output.force_ned, ref.yaw, meas.battery_v)
        if self._learns_hover_thrust and (self.session.state != "TAKEOFF" or (self.session.altitude_m() or 0.0) > 0.1):
            # in the air: let a learned hover-thrust model see the thrust that acted
            self.thrust_model.observe(now, meas.velocity_ned, thrust * math.cos(self.last_setpoint.tilt_rad))
        return q, thrust

    def _setpoint(self, force_ned, yaw: float, battery_v: float):
        """u_T (N, NED) → attitude q (body FRD → NED) + normalized thrust (seed 003 eq. 3, P_V⁻¹)."""
        sp = self.setpoint_builder.build(force_ned, yaw, battery_v)
        self.last_setpoint = sp
        return sp.q_wxyz, sp.thrust_norm

    def _request_streams(self) -> None:
        h = self._stream_request_handle
        if h is not None and not h.done:
            return
        command, params = self._stream_requests.popleft()
        self._stream_request_handle = self.link.command(command, *params, retries=1)

    # ---- link quality (gcs.linkquality) -------------------------------------------------------
    def link_quality(self) -> dict:
        """Loss %, TIMESYNC delay/jitter, late setpoints, flood drops, plausibility rejections, and the
        warnings over their thresholds: ``{"figures": {...}, "warnings": [...]}``."""
        fig = self.link_quality_monitor.figures(self.link.stats, self.flood_guard.counters)
        fig["telemetry_rejected"] = float(self.plausibility.counters.rejected_total)
        warnings = self.link_quality_monitor.warnings(fig)
        if fig["telemetry_rejected"]:
            warnings.append(f"{fig['telemetry_rejected']:.0f} implausible telemetry sample(s) rejected")
        return {"figures": fig, "warnings": warnings}

    def link_quality_extra(self) -> dict:
        """The link-quality figures for results.json ``extra`` (``link_*`` keys, ``link_warnings``)."""
        lq = self.link_quality()
        out: dict = {f"link_{k}": v for k, v in lq["figures"].items()}
        out["link_warnings"] = list(lq["warnings"])
        return out

    def _warn_link(self, now: float) -> None:
        """Each link-quality warning once as an event when it first appears (loud, not repeated)."""
        for w in self.link_quality()["warnings"]:
            kind = " ".join(word for word in w.split()[:3] if not any(ch.isdigit() for ch in word))
            if kind not in self._link_warned:
                self._link_warned.add(kind)
                self._gcs_event(4, f"LINK QUALITY: {w}")

    # ---- views -------------------------------------------------------------------------------
    def snapshot(self) -> snap.StationSnapshot:
        """A consistent read-only picture for the dashboard (safe to call from another thread)."""
        with self._lock:
            return self._build_snapshot()

    def _build_snapshot(self) -> snap.StationSnapshot:
        now = self.clock()
        st = self.link.state
        stats = self.link.stats
        hb_age = st.age("heartbeat", now)
        connected = hb_age < 3.0
        reasons = []
        if not st.ready_to_arm and st.has("sys_status"):
            reasons.append("vehicle pre-arm checks failing")
        reasons += [f"{s} unhealthy" for s in st.unhealthy_sensors()]
        if self.session.state in ("IDLE", "LANDED", "FAILED"):
            reasons += self.session.preflight_problems(now) if connected else ["no vehicle heartbeat"]
        if self.session.failure:
            reasons.append(self.session.failure)
        flight_time = 0.0
        if self.session.flight_started_at is not None and st.armed:
            flight_time = now - self.session.flight_started_at
        link = snap.LinkSummary(
            connected=connected, link_lost=st.has("heartbeat") and not connected,
            heartbeat_age_s=None if math.isinf(hb_age) else hb_age,
            rx_rates_hz=dict(stats.rx_rates_hz),
            loss_pct=stats.recent_loss_pct if stats.recent_loss_pct is not None else stats.loss_pct,
            delay_ms=None if stats.delay_s is None else 1000.0 * stats.delay_s,
            tx_rate_hz=stats.tx_setpoint_rate_hz)
        vehicle = snap.VehicleSummary(
            armed=st.armed, flight_mode=st.flight_mode, landed_state=st.landed_state,
            system_status=st.system_status,
            failsafe=st.system_status in ("CRITICAL", "EMERGENCY") or self.session.state == "TELEMETRY_LOST",
            ready_to_arm=st.ready_to_arm and not reasons, not_ready_reasons=tuple(dict.fromkeys(reasons)),
            battery_v=st.battery_v, battery_pct=None if st.battery_remaining is None else 100.0 * st.battery_remaining,
            flight_time_s=flight_time)
        step = self.last_step
        ref = self.session.reference if self.session.state in CONTROL_STATES + ("TELEMETRY_LOST",) else None
        motion = snap.MotionSummary(
            position_ned=_vec(st.position_ned), velocity_ned=_vec(st.velocity_ned),
            attitude_rpy_deg=_rpy_deg(st.q_wxyz),
            setpoint_position_ned=_vec(ref.position_ned) if ref is not None else None,
            setpoint_attitude_rpy_deg=_rpy_deg(step.setpoint_q_wxyz) if step is not None else None,
            setpoint_thrust=step.setpoint_thrust if step is not None else None)
        lo = self.last_output
        gains = {}
        try:
            gains = dict(self.controller.key_gains())
        except Exception:
            pass
        controller = snap.ControllerSummary(
            name=self.controller_name, key_gains=gains,
            force_ned_N=_vec(lo.force_ned) if lo is not None else None,
            disturbance_force_ned_N=_vec(getattr(lo, "disturbance_force_ned", None)) if lo is not None else None,
            disturbance_torque_frd_Nm=_vec(getattr(lo, "disturbance_torque_frd", None)) if lo is not None else None)
        extra = {"malformed_frames": float(stats.malformed), "frames_in": float(stats.frames_in),
                 "frames_out": float(stats.frames_out)}
        sim_fd = getattr(self.simctl, "force_dist_ned_N", None)
        if sim_fd is not None:  # the bundled sim's true disturbance, next to the estimate
            extra.update({"sim_force_dist_n_N": sim_fd[0], "sim_force_dist_e_N": sim_fd[1],
                          "sim_force_dist_d_N": sim_fd[2]})
        sim_td = getattr(self.simctl, "torque_dist_frd_Nm", None)
        if sim_td is not None:
            extra.update({"sim_torque_dist_x_Nm": sim_td[0], "sim_torque_dist_y_Nm": sim_td[1],
                          "sim_torque_dist_z_Nm": sim_td[2]})
        if self.session.target_alt_m:
            extra["target_alt_m"] = self.session.target_alt_m
        age50, age99 = self.pose_age_ms()
        if age99 is not None:  # position age at the control steps (measurement-synchronous loop)
            extra["pose_age_p50_ms"], extra["pose_age_p99_ms"] = age50, age99
        wait99 = self.pose_wait_ms()[1]
        if wait99 is not None:
            extra["pose_wait_p99_ms"] = wait99
        lq = self.link_quality()
        extra.update({f"link_{k}": v for k, v in lq["figures"].items()})
        extra["link_warnings"] = float(len(lq["warnings"]))
        return snap.StationSnapshot(
            t=now, session_state=self.session.state, link=link, vehicle=vehicle, motion=motion,
            controller=controller, events=tuple(list(self.events)[-30:]),
            tlog_path=str(self.tlog_path) if self.tlog_path is not None else None,
            sim_wind_ned=self._sim_wind, sim_fans_on=self._sim_fans, sim_fans_state=self.fans_state(),
            loop_jitter_p99_ms=self.loop_jitter_p99_ms, extra=extra)

    # ---- shutdown ----------------------------------------------------------------------------
    def begin_shutdown(self) -> str:
        """Start leaving the vehicle safe (Hold, or landing if low, or disarm on the ground).

        Non-blocking; keep ticking until :attr:`shutdown_complete` (or use :meth:`shutdown`).
        Returns what was started: "hold", "land", "disarm" or "nothing".
        """
        with self._lock:
            self.shutting_down = True
            self._shutdown_action = self.session.shutdown_request()
            self._shutdown_started = self.clock()
            return self._shutdown_action

    @property
    def shutdown_complete(self) -> bool:
        action = getattr(self, "_shutdown_action", None)
        if action is None:
            return False
        if action == "nothing":
            return True
        h = self.session.pending_command
        if action == "disarm":
            return not self.link.state.armed
        return h is None or h.done

    def shutdown(self, timeout_s: float = 2.0, sleep: Callable[[float], None] | None = None) -> str:
        """Real-time shutdown: begin, tick until the vehicle confirmed (or ``timeout_s``), close.

        Never leaves a streaming-then-silent vehicle: Hold/Land is commanded before the stream
        stops, and even if that command is lost PX4's offboard-loss failsafe (COM_OF_LOSS_T)
        takes over.
        """
        import time

        sleep = sleep or time.sleep
        runner = self.runner
        if runner is not None and getattr(runner, "running", False):
            runner.stop()  # this method ticks on its own from here on
        if self.closed:
            return getattr(self, "_shutdown_action", "nothing")
        action = self.begin_shutdown()
        t0 = self.clock()
        while not self.shutdown_complete and self.clock() - t0 < timeout_s:
            self.tick()
            sleep(self.dt)
        h = self.session.pending_command
        if h is not None and h.done:
            self._gcs_event(6 if h.accepted else 3, f"shutdown {action}: {h.result.value}")
        self.close()
        return action

    def close(self) -> None:
        with self._lock:
            if not self.closed:
                self.closed = True
                self.link.close()
                close = getattr(self.simctl, "close", None)
                if close is not None:
                    close()
