"""PX4 flight modes as the simulated commander knows them, and the small MAVLink vocabulary its
answers use: MAV_RESULT, MAV_LANDED_STATE and MAV_SEVERITY values, and :class:`Outcome`.

Leaf of plant_sim.autopilot: imports nothing from the commander's other modules.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

NAN = float("nan")

# MAV_RESULT values (kept local so this module does not need pymavlink)
RESULT_ACCEPTED = 0
RESULT_TEMPORARILY_REJECTED = 1
RESULT_DENIED = 2
RESULT_UNSUPPORTED = 3
RESULT_FAILED = 4

# MAV_LANDED_STATE
LANDED_UNDEFINED, LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 0, 1, 2, 3, 4

# MAV_SEVERITY
SEV_CRITICAL, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 4, 5, 6
class FlightMode(Enum):
    """PX4 modes the sim implements: value = (main mode, sub mode) of PX4's custom_mode."""

    MANUAL = (1, 0)
    OFFBOARD = (6, 0)
    HOLD = (4, 3)      # AUTO.LOITER
    TAKEOFF = (4, 2)   # AUTO.TAKEOFF
    LAND = (4, 6)      # AUTO.LAND (also PX4's Descend)
    MISSION = (4, 4)   # AUTO.MISSION
    RTL = (4, 5)       # AUTO.RTL

    @property
    def custom_mode(self) -> int:
        """PX4 custom_mode packing: byte 2 = main mode, byte 3 = sub mode."""
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @property
    def label(self) -> str:
        return {"MANUAL": "Manual", "OFFBOARD": "Offboard", "HOLD": "Hold", "TAKEOFF": "Takeoff",
                "LAND": "Land", "MISSION": "Mission", "RTL": "Return"}[self.name]

    @classmethod
    def from_px4(cls, main: int, sub: int) -> "FlightMode | None":
        """The mode for PX4 (main, sub); None if the sim does not implement it.

        AUTO with sub mode 0 means LOITER; POSCTL/ALTCTL (no RC here) are mapped to Hold.
        """
        if main == 4 and sub == 0:
            sub = 3
        if main in (2, 3):  # ALTCTL, POSCTL: hold position without sticks
            return cls.HOLD
        for mode in cls:
            if mode.value == (main, sub) or (mode is cls.MANUAL and main == 1):
                return mode
        return None


@dataclass(frozen=True)
class Outcome:
    """Result of a command: MAV_RESULT and a human-readable reason (empty when accepted)."""

    result: int
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result == RESULT_ACCEPTED


#: modes flown by the onboard position controller (and the navigator)
# a tuple, not a set: membership is tested several times per service point, and a set would hash the
# member through Enum.__hash__ (a Python-level call) each time; a tuple compares identities in C
POSITION_MODES = (FlightMode.HOLD, FlightMode.LAND, FlightMode.TAKEOFF, FlightMode.RTL, FlightMode.MISSION)
