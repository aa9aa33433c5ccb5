"""Failsafes of the simulated PX4: offboard loss (COM_OF_LOSS_T → COM_OBL_RC_ACT), data-link loss
(NAV_DLL_ACT), lost mode requirements, and PX4's fallback order (failsafe/framework.cpp):
Hold → Return → Land → Descend → Terminate. Times in s of simulated time.
"""

from __future__ import annotations

import math

from plant_sim.autopilot.flight_modes import SEV_CRITICAL, FlightMode


class Failsafes:
    """Failsafe checks and actions.

    A mixin of :class:`plant_sim.autopilot.commander.Commander`: it works on the commander's state,
    which ``Commander.__init__`` sets up.
    """

    def _check_failsafes(self, now: float) -> None:
        p = self.params
        self._check_mode_requirements(now)
        if self.mode is FlightMode.OFFBOARD and self.armed:
            if now - self.last_offboard_t > p["COM_OF_LOSS_T"]:
                self.counters["offboard_losses"] += 1
                self._failsafe(now, "offboard signal lost", self._offboard_loss_action())
        if p.get_int("NAV_DLL_ACT") != 0 and self.armed and not self.landed and not self._gcs_link_lost:
            if now - self._last_gcs_heartbeat > p["COM_DL_LOSS_T"] and self._last_gcs_heartbeat > -math.inf:
                self._gcs_link_lost = True
                action = {1: "hold", 2: "rtl", 3: "land", 5: "terminate", 6: "disarm"}.get(p.get_int("NAV_DLL_ACT"), "hold")
                self._failsafe(now, "no connection to GCS", action)

    def _offboard_loss_action(self) -> str:
        """COM_OBL_RC_ACT → action. Without RC: 0 position, 1 altitude, 2 stabilized, 5 hold → Hold;
        3 Return, 4 Land; 6 terminate / 7 disarm → disarm. Unavailable modes fall back (_failsafe)."""
        return {3: "rtl", 4: "land", 6: "terminate", 7: "disarm"}.get(self.params.get_int("COM_OBL_RC_ACT"), "hold")

    def fallback_action(self, action: str, now: float | None = None) -> str:
        """PX4's failsafe fallback (failsafe/framework.cpp): the first of Hold → Return → Land →
        Descend → Terminate, from ``action`` on, whose mode can run now."""
        now = self.now if now is None else now
        if action in ("terminate", "disarm"):
            return action
        chain = ("hold", "rtl", "land", "descend")
        modes = {"hold": FlightMode.HOLD, "rtl": FlightMode.RTL, "land": FlightMode.LAND}
        for candidate in chain[chain.index(action):]:
            if candidate == "descend" or not self.mode_refusal(modes[candidate], now):
                return candidate
        return "terminate"

    def _failsafe(self, now: float, reason: str, action: str) -> None:
        action = self.fallback_action(action, now)
        self.failsafe = True
        self.failsafe_reason = reason
        label = {"hold": "Hold", "rtl": "Return", "land": "Land", "descend": "Descend", "terminate": "Terminate",
                 "disarm": "Disarm"}[action]
        self._event(SEV_CRITICAL, f"Failsafe: {reason} - {label}")
        if action in ("hold", "rtl", "land", "descend"):
            mode = {"hold": FlightMode.HOLD, "rtl": FlightMode.RTL}.get(action, FlightMode.LAND)
            self._enter_mode(mode, now, announce=False)
            if action == "descend":
                self._descend_blind = True
            self.failsafe = True
        else:
            self._enter_mode(FlightMode.HOLD, now, announce=False)
            self._disarm(reason)
