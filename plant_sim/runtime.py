"""SimRuntime: the one loop that runs the simulated PX4 — physics, inputs, commander, telemetry.

The runtime is clock-independent: it advances the vehicle's *simulated* time with
:meth:`SimRuntime.run_until`. Callers decide what "until" means:

- real time (``plant-sim serve``): ``run_until(time.monotonic() - t0)`` then sleep until
  :meth:`next_event_time` (or until a socket becomes readable);
- fast lock-step (trials, tests): ``run_until(t_next_gcs_tick)`` on a MemoryPipe whose clock is
  ``vehicle.t``.

Both paths run exactly the same code. Between service points the vehicle integrates in one
``advance()`` call (whole physics steps). Service points are at every telemetry due time, every
due time of a delayed datagram and every commander step; on real transports (UDP, whose arrivals
cannot be predicted) also at most ``input_period_s`` (4 ms) apart. In-memory lock-step pipes
announce every arrival (``next_due``), so there the runtime needs no periodic polling and a 50 Hz
tick costs one ``advance()`` and one service point.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

import numpy as np

from plant_sim.autopilot.commander import Commander
from plant_sim.autopilot.params_store import ParamStore
from plant_sim.mavlink_endpoint import MavlinkEndpoint
from plant_sim.telemetry import MINIMAL_RATES_HZ, LocalEstimate, MocapEstimator

#: ``LocalEstimate`` from a tuple in field order (t, position_ned, velocity_ned, q_wxyz, samples,
#: omega_frd, refreshed_at): ≈ 0.1 µs cheaper than calling the class (built at every service point)
_estimate_from_fields: Callable[[tuple], LocalEstimate] = partial(tuple.__new__, LocalEstimate)


class SimRuntime:
    """Runs ``vehicle`` + ``commander`` + ``endpoint`` on the vehicle's simulated clock.

    ``truth_sink(runtime)`` (optional) is called at every service point at ≥ ``truth_period_s``
    spacing — the real-time truth log hooks in here.

    Mocap out (for a ground station that takes the mocap directly, e.g. a NatNet server):
    :meth:`add_mocap_listener` registers ``callback(samples)``; it receives every released mocap
    sample (:class:`plant_sim.state.MocapSample`: capture time ``t``, ``position_ned`` m, ``q_wxyz``,
    ``t_available``), oldest first, exactly once, at the service point of its availability (with a
    listener registered the runtime services at each availability time, also in lock-step).
    """

    def __init__(self, vehicle, endpoint: MavlinkEndpoint, commander: Commander, *,
                 estimator: MocapEstimator | None = None, input_period_s: float = 0.004,
                 truth_sink: Callable[["SimRuntime"], None] | None = None, truth_period_s: float = 0.02) -> None:
        self.vehicle = vehicle
        self.endpoint = endpoint
        self.commander = commander
        self.estimator = estimator
        #: the latest onboard estimate (immutable; replaced, with the consumers told, at each refresh)
        self.estimate: LocalEstimate = commander.estimate
        self.input_period_s = float(input_period_s)
        self.physics_dt = 1.0 / float(vehicle.rate_hz)
        self.truth_sink = truth_sink
        self.truth_period_s = truth_period_s
        self._next_truth = 0.0
        self.service_points = 0
        self._last_service_t = -math.inf
        self._mocap_listeners: list[Callable[[list], None]] = []
        # a vehicle with its own current-time estimate (SimVehicle: EKF2 + output predictor) is read
        # at every service instant, so telemetry always carries the estimate of its send time
        self._estimate_every_instant = hasattr(vehicle, "estimate_values")
        # the vehicle's capabilities, looked up once here (not on every service point)
        self._vehicle_estimate_values: Callable[[], tuple] | None = getattr(vehicle, "estimate_values", None)
        self._vehicle_mocap_due: Callable[[], float] | None = getattr(vehicle, "next_mocap_available", None)
        # a vehicle that can discard its mocap samples unbuilt, when it also estimates on its own (the
        # runtime then needs the samples only for mocap listeners)
        self._drop_mocap: Callable[[], None] | None = (getattr(vehicle, "drop_mocap_samples", None)
                                                       if estimator is None else None)
        # in-memory transports announce every arrival (next_due): no need to poll them every 4 ms
        self._inputs_predictable = all(getattr(link.transport, "arrivals_predictable", False)
                                       for link in endpoint.links)
        self._transport_dues = [link.transport.next_due for link in endpoint.links
                                if callable(getattr(link.transport, "next_due", None))]

    # ------------------------------------------------------------------ construction helper
    @classmethod
    def build(cls, vehicle, transports, *, params: ParamStore | None = None,
              rates_hz=None, sysid: int = 1, compid: int = 1, stream_phase_s: float | None = None,
              **kwargs) -> "SimRuntime":
        """Wire estimate → commander → endpoint → runtime for ``vehicle`` and ``transports``
        (a mapping name → Transport; "gcs" gets GCS-link rates, others API-link rates).

        Uses the vehicle's own onboard estimate (``vehicle.estimate()``) when it has one, otherwise an
        alpha-beta filter on ``vehicle.mocap_samples()``. MPC_THR_HOVER starts at the vehicle's true
        hover thrust (PX4 users set it per airframe) unless ``params`` overrides it; the onboard hover
        thrust estimator refines it in flight.

        ``rates_hz`` (link name → {message id: Hz}): default PX4-like API/GCS link rates on real
        transports; on in-memory lock-step pipes :data:`plant_sim.telemetry.MINIMAL_RATES_HZ`
        (HEARTBEAT, LOCAL_POSITION_NED and ATTITUDE_QUATERNION at 50 Hz, SYS_STATUS,
        EXTENDED_SYS_STATE, BATTERY_STATUS) — anything else when a client asks (SET_MESSAGE_INTERVAL).

        ``stream_phase_s`` offsets all telemetry streams. Default: on real transports (UDP) the
        mocap latency, so each LOCAL_POSITION_NED leaves as soon as its sample exists; on in-memory
        lock-step pipes 0, so telemetry falls on the runner's tick instants (a lock-step ground
        station reads only at its ticks, so it sees the same samples, with half the service points).
        """
        estimator = None
        if hasattr(vehicle, "estimate"):
            estimate = LocalEstimate()
        else:
            estimator = MocapEstimator()
            estimate = estimator.estimate
        params = params if params is not None else ParamStore()
        hover = None
        if hasattr(vehicle, "hover_thrust_norm") and "MPC_THR_HOVER" not in params.overridden:
            hover = float(vehicle.hover_thrust_norm())
        commander = Commander(vehicle, params, estimate, hover_thrust=hover)
        lock_step = all(getattr(t, "arrivals_predictable", False) for t in dict(transports).values())
        if rates_hz is None and lock_step:  # fast mode: PX4's essentials; clients ask for more
            rates_hz = {name: MINIMAL_RATES_HZ for name in dict(transports)}
        if stream_phase_s is None:
            stream_phase_s = 0.0 if lock_step else float(vehicle.mocap_params.latency_s)
        phase = stream_phase_s
        endpoint = MavlinkEndpoint(vehicle, commander, transports, sysid=sysid, compid=compid,
                                   rates_hz=rates_hz, estimate=estimate, stream_phase_s=phase)
        runtime = cls(vehicle, endpoint, commander, estimator=estimator, **kwargs)
        runtime._refresh_estimate(force=True)
        return runtime

    # ------------------------------------------------------------------ the loop
    @property
    def t(self) -> float:
        """Simulated time, s."""
        return float(self.vehicle.t)

    def add_mocap_listener(self, callback: Callable[[list], None]) -> None:
        """Call ``callback(samples)`` with the mocap samples released at each service point (see the
        class docstring); from now on the runtime also services at every sample's availability time."""
        self._mocap_listeners.append(callback)

    def remove_mocap_listener(self, callback: Callable[[list], None]) -> None:
        self._mocap_listeners.remove(callback)

    def _refresh_estimate(self, force: bool = False) -> None:
        """Build the next onboard estimate and hand it to the commander and the endpoint: at every
        service instant for a vehicle with a current-time estimate, else when a new mocap sample
        arrived (or ``force``).

        The runtime is the consumer of ``vehicle.mocap_samples()`` and hands them to the mocap
        listeners.
        """
        if self._drop_mocap is not None and not self._mocap_listeners:
            # a vehicle with its own estimate and nobody listening: the samples are not built at all
            self._drop_mocap()
            samples = None
        else:
            samples = self.vehicle.mocap_samples()
        if samples and self._mocap_listeners:
            for listener in list(self._mocap_listeners):
                listener(samples)
        if self.estimator is not None:
            if samples:
                self._publish(self.estimator.feed(samples))
            return
        if not (samples or force or self._estimate_every_instant):
            return
        t, pos, vel, q, omega, pos_t = self._estimate_values()
        # the per-tick path: the record built straight from its fields (no Python-level __new__) and
        # handed over inline (one call per consumer)
        est = _estimate_from_fields((float(pos_t), pos, vel, q, self.estimate.samples + 1, omega, float(t)))
        self.estimate = est
        self.commander.set_estimate(est)
        self.endpoint.set_estimate(est)

    def _publish(self, estimate: LocalEstimate) -> None:
        """Make ``estimate`` the current one, for the runtime, the commander and the endpoint."""
        self.estimate = estimate
        self.commander.set_estimate(estimate)
        self.endpoint.set_estimate(estimate)

    def _estimate_values(self) -> tuple:
        """The vehicle's onboard estimate as plain floats (t, pos, vel, q, omega tuples, position_time)."""
        values = self._vehicle_estimate_values
        if values is not None:  # SimVehicle: floats straight from its state (no arrays per tick)
            return values()
        est = self.vehicle.estimate()
        return (est.t, tuple(np.asarray(est.position_ned, dtype=float).tolist()),
                tuple(np.asarray(est.velocity_ned, dtype=float).tolist()),
                tuple(np.asarray(est.q_wxyz, dtype=float).tolist()),
                tuple(np.asarray(est.omega_frd, dtype=float).tolist()), est.position_time)

    def service(self) -> None:
        """Everything that happens at one instant: estimate, inputs, commander, telemetry."""
        t = float(self.vehicle.t)
        endpoint, commander = self.endpoint, self.commander
        endpoint.service_t = commander.service_t = t  # one clock read per instant
        try:
            if t == self._last_service_t:  # already serviced this instant: only new input
                if not self._inputs_predictable or self._input_due_now(t):
                    endpoint.poll()
                return
            self._last_service_t = t
            self.service_points += 1
            self._refresh_estimate(force=commander.next_step_time() <= t)
            if self._poll_would_act(t):
                endpoint.poll()
            commander.update(t)
            endpoint.emit_due()
            if self.truth_sink is not None and t >= self._next_truth - 1e-9:
                nxt = self._next_truth + self.truth_period_s
                self._next_truth = nxt if nxt > t else t + self.truth_period_s  # phase-locked
                self.truth_sink(self)
        finally:
            endpoint.service_t = commander.service_t = None

    def next_event_time(self, t: float | None = None) -> float:
        """Next simulated time something is due (telemetry, commander, a delayed datagram), capped
        at ``input_period_s`` from now (``t``, default the vehicle's time) on real transports."""
        if t is None:
            t = self.t
        nxt = self.endpoint.next_due()
        if not self._inputs_predictable and t + self.input_period_s < nxt:
            nxt = t + self.input_period_s
        if self._mocap_listeners:
            mocap_due = self._vehicle_mocap_due
            d = mocap_due() if mocap_due is not None else None
            if d is not None and t + 1e-9 < d < nxt:
                nxt = d
        cmd_next = self.commander.next_step_time()
        if cmd_next < nxt:
            nxt = max(cmd_next, t)  # -inf = "step now" (a mode entered at an input-only service point)
        predictable = self._inputs_predictable
        for due in self._transport_dues:
            d = due()
            # a real-time transport's queue runs on the wall clock: a datagram due at or before the
            # (slightly ahead) physics time still needs a service once the wall reaches it
            if d is not None and d < nxt and (d > t + 1e-9 or not predictable):
                nxt = d
        return nxt

    def _poll_would_act(self, t: float) -> bool:
        """Whether ``endpoint.poll()`` at instant ``t`` could do anything: always on real transports; on
        predictable ones only with a datagram due now, a frame waiting in a link's outbox or a commander
        event to relay (otherwise poll() would receive nothing, flush nothing and relay nothing)."""
        if not self._inputs_predictable or self.commander.has_events:
            return True
        for link in self.endpoint.links:
            if link.outbox:
                return True
        return self._input_due_now(t)

    def _input_due_now(self, t: float) -> bool:
        """Whether a (predictable) transport holds a datagram due at ``t``."""
        for due in self._transport_dues:
            d = due()
            if d is not None and d <= t + 1e-9:
                return True
        return False

    def run_until(self, t_end: float) -> None:
        """Advance simulated time to ``t_end`` (s), servicing inputs/outputs along the way."""
        vehicle = self.vehicle
        if (vehicle.t != self._last_service_t or not self._inputs_predictable
                or self._input_due_now(float(vehicle.t))):
            self.service()   # (an instant already serviced, with no input due: service() would do nothing)
        dt_phys = self.physics_dt
        while True:
            t = float(vehicle.t)
            remaining = t_end - t
            if remaining < 0.5 * dt_phys:
                break
            target = self.next_event_time(t)
            if target > t_end:
                target = t_end
            # align on the physics grid, at least one step
            steps = max(1, int(math.ceil((target - t) / dt_phys - 1e-6)))
            vehicle.advance(steps * dt_phys)
            self.service()

    def close(self) -> None:
        """Close every transport and the truth sink (if it has ``close``)."""
        for link in self.endpoint.links:
            try:
                link.transport.close()
            except OSError:
                pass
        close = getattr(self.truth_sink, "close", None)
        if callable(close):
            close()

    def stats(self) -> dict[str, float]:
        out: dict[str, float] = dict(self.endpoint.stats())
        out["service_points"] = self.service_points
        for link in self.endpoint.links:
            for key, value in dict(getattr(link.transport, "stats", None) or {}).items():
                out[f"{link.name}.{key}"] = value
        return out


__all__ = ["SimRuntime"]
