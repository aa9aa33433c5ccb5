"""PX4's multicopter land detector (MulticopterLandDetector.cpp) on the sim's ground contact, and
the auto-disarm after landing (COM_DISARM_LAND) or without take-off (COM_DISARM_PRFLT).

Times in s of simulated time; positions and velocities NED (m, m/s); thrust normalized 0..1.
"""

from __future__ import annotations

import math

from plant_sim.autopilot.flight_modes import POSITION_MODES, SEV_INFO, FlightMode


class LandDetector:
    """Landed / ground-contact state and auto-disarm.

    A mixin of :class:`plant_sim.autopilot.commander.Commander`: it works on the commander's state,
    which ``Commander.__init__`` sets up.
    """

    def _update_land_detector(self, now: float) -> None:
        """PX4's multicopter land detector on the sim's contact model (MulticopterLandDetector.cpp).

        Ground contact = resting on the ground plane z = 0, slow, *and* low thrust: the collective
        sent is at most MPC_THR_MIN + 30 % of (hover − MPC_THR_MIN). Landed additionally needs the
        minimum thrust (10 % of that range; MPC_MANTHR_MIN + 0.01 in modes without climb-rate
        control), held 0.3 s. So a vehicle the controller pushes up is never "landed", however
        slowly it leaves the ground. Landed ends at once when the thrust rises above the minimum
        (PX4's maybe-landed test fails) or when the vehicle has been off the ground for 0.1 s.
        Simplifications: the sim's contact and true speed stand in for the estimate's "no movement"
        tests, one 0.3 s stage stands for PX4's three LNDMC_TRIG_TIME / 3 stages, and PX4's
        "commanded descent" condition on ground contact in climb-rate modes is not modelled.

        While airborne and more than 0.3 m above the ground by the estimate, nothing can have
        changed and the (costly) true-state read is skipped."""
        if not self.landed and self.estimate.position_ned[2] < -0.3:
            self._landed_since = 0.0
            self.ground_contact = self._resting = False
            return
        if not self.armed:  # PX4: disarmed counts as ground contact
            self.ground_contact = True
        state = self.vehicle.state
        on_ground = bool(state.landed)
        self._resting = on_ground
        vel = state.velocity_ned
        slow = abs(float(vel[2])) < 0.5 and math.hypot(float(vel[0]), float(vel[1])) < 1.0
        thrust = float(self.applied[3])
        p = self.params
        thr_min = p["MPC_THR_MIN"]
        hover = self.position_control.hover_thrust
        climb_rate_control = (self.mode in POSITION_MODES
                              or (self.mode is FlightMode.OFFBOARD and self._offboard_kind == "position"))
        low_thrust = thrust <= thr_min + (hover - thr_min) * 0.3
        min_thrust = thrust <= (thr_min + (hover - thr_min) * 0.1 if climb_rate_control
                                else p["MPC_MANTHR_MIN"] + 0.01)
        if self.armed:
            self.ground_contact = on_ground and slow and low_thrust
        else:  # disarmed (a kill in the air): no thrust criterion, resting on the ground is enough
            min_thrust = True
        if self.landed:
            if not self.armed:
                self._airborne_since = -math.inf
                return
            if not min_thrust:
                self.landed = False
                self._has_flown = True
                self._airborne_since = -math.inf
            elif not on_ground:
                if self._airborne_since == -math.inf:
                    self._airborne_since = now
                if now - self._airborne_since >= 0.1:
                    self.landed = False
                    self._has_flown = True
            else:
                self._airborne_since = -math.inf
        else:
            if on_ground and slow and min_thrust:
                if self._landed_since <= 0.0:
                    self._landed_since = now if now > 0.0 else 1e-9
                if now - self._landed_since >= 0.3:
                    self.landed = True
                    self._airborne_since = -math.inf
                    self._event(SEV_INFO, "Landing detected")
            else:
                self._landed_since = 0.0

    def _check_auto_disarm(self, now: float) -> None:
        if not self.armed or not self.landed:
            return
        p = self.params
        if self._has_flown:
            delay = p["COM_DISARM_LAND"]
            since = self._landed_since if self._landed_since > 0.0 else now
            if delay >= 0.0 and now - since >= max(delay, 0.0) + 0.3:
                self._disarm("landed")
        else:
            delay = p["COM_DISARM_PRFLT"]
            if delay > 0.0 and now - self._arm_time >= delay:
                self._disarm("no takeoff")
