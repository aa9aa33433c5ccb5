"""The simulated PX4's parameter protocol (PARAM_REQUEST_LIST/READ, PARAM_SET → PARAM_VALUE), with
PX4's bytewise encoding of integer parameters.
"""

from __future__ import annotations

import math
import struct

from plant_sim.autopilot.commander import SEV_WARNING
from plant_sim.autopilot.params_store import ParamError
from plant_sim.telemetry import mavlink
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from plant_sim.mavlink_decode import DecodedFrame as Frame
    from plant_sim.mavlink_endpoint import Link

m = mavlink
isfinite = math.isfinite


def _finite(x: float) -> bool:
    return x == x and x not in (math.inf, -math.inf)



class ParamProtocol:
    """Handlers of :class:`plant_sim.mavlink_endpoint.MavlinkEndpoint` (a mixin: it uses the endpoint's
    commander, clock, links, counters and ``_targets_us``)."""

    # ------------------------------------------------------------------ parameters
    def _param_value(self, link: Link, name: str) -> None:
        store = self.commander.params
        spec = store.spec(name)
        value = store.get(name)
        if spec.is_int:  # PX4 bytewise encoding: the int32's bytes in the float field
            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        else:
            wire = value
        link.queue(m.MAVLINK_MSG_ID_PARAM_VALUE, name.encode(), wire, spec.mav_type, len(store),
                   store.index_of(name))

    def _on_param_request_list(self, link: Link, frame: Frame) -> None:
        if not self._targets_us(frame.msg.target_system, frame.msg.target_component):
            return
        for name in self.commander.params.names:
            self._param_value(link, name)

    def _on_param_request_read(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        store = self.commander.params
        name = msg.param_id
        if msg.param_index >= 0:
            if msg.param_index >= len(store):
                self.counters["param_rejected"] += 1
                return
            name = store.names[msg.param_index]
        if name not in store:
            self.counters["param_rejected"] += 1
            return
        self._param_value(link, name)

    def _on_param_set(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        store = self.commander.params
        name = msg.param_id
        if name not in store:
            self.counters["param_rejected"] += 1
            self._statustext(SEV_WARNING, f"Param {name[:16]} unknown")
            return
        value = float(msg.param_value)
        if store.spec(name).is_int:
            as_int = struct.unpack("<i", struct.pack("<f", msg.param_value))[0]
            spec = store.spec(name)
            if spec.min <= as_int <= spec.max:
                value = float(as_int)  # bytewise (PX4/MAVSDK); else a C-cast float from a simple client
        try:
            store.set(name, value)
        except ParamError as exc:
            self.counters["param_rejected"] += 1
            self._statustext(SEV_WARNING, f"Param rejected: {exc}")
        self._param_value(link, name)  # always answer with the value now in force

