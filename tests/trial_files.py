"""Short trial files for tests: the canonical hover_wind shortened to one gust."""

from __future__ import annotations


def short_gust_trial(name: str, controllers: list[str], gust_s: tuple[float, float], duration_s: float,
                     settle_s: float) -> str:
    """TOML text of hover_wind cut to ``duration_s`` with a 4 m/s east gust from ``gust_s[0]`` to
    ``gust_s[1]`` (light turbulence); scored from ``settle_s`` (after take-off) to the end."""
    names = ", ".join(f'"{c}"' for c in controllers)
    on, off = gust_s
    return f"""
base = "hover_wind"
name = "{name}"
description = "hover_wind shortened for tests: 4 m/s gust from {on:g} s to {off:g} s"
duration_s = {duration_s:.1f}
controllers = [{names}]
[wind]
kind = "sum"
[[wind.parts]]
kind = "schedule"
velocity_ned_mps = [0.0, 4.0, 0.0]
t_on_s = {on:.1f}
t_off_s = {off:.1f}
ramp_tau_s = 0.5
[[wind.parts]]
kind = "dryden"
sigma_mps = [0.1, 0.1, 0.05]
length_scale_m = [3.0, 3.0, 1.5]
airspeed_mps = 4.0
[metrics]
window_s = [{settle_s:.1f}, {duration_s:.1f}]
quiet_window_s = [{settle_s:.1f}, {on:.1f}]
airborne_after_s = {settle_s:.1f}
"""


def still_air_gust_trial(name: str, controllers: list[str], quiet_s: tuple[float, float], gust_s: tuple[float, float],
                         duration_s: float) -> str:
    """TOML text of hover_wind with no turbulence at all: still air over ``quiet_s`` (scored as the
    quiet window: RMS there is the loop's own noise, a limit cycle shows), then a 4 m/s east gust
    over ``gust_s`` (MaxAE_y); scored from ``quiet_s[0]`` to the end."""
    names = ", ".join(f'"{c}"' for c in controllers)
    on, off = gust_s
    return f"""
base = "hover_wind"
name = "{name}"
description = "hover_wind for tests: still air {quiet_s[0]:g}-{quiet_s[1]:g} s, 4 m/s gust {on:g}-{off:g} s, no turbulence"
duration_s = {duration_s:.1f}
controllers = [{names}]
[wind]
kind = "sum"
[[wind.parts]]
kind = "schedule"
velocity_ned_mps = [0.0, 4.0, 0.0]
t_on_s = {on:.1f}
t_off_s = {off:.1f}
ramp_tau_s = 0.5
[metrics]
window_s = [{quiet_s[0]:.1f}, {duration_s:.1f}]
quiet_window_s = [{quiet_s[0]:.1f}, {quiet_s[1]:.1f}]
airborne_after_s = {quiet_s[0]:.1f}
"""
