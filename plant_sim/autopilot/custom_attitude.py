"""Custom onboard attitude laws (where a real user would put them: a custom PX4 module replacing
mc_att_control + mc_rate_control), selected by the vehicle file's ``[autopilot] attitude_controller``:

- ``"px4"`` (default): the PX4-like attitude + rate control of the numba kernel;
- ``"tsmc_gndob"``: seed 002's rotational loop (plant_sim.autopilot.tsmc_attitude, gains as printed,
  β3 from the α3 reaching rate as in configs/trials/spiral_seed002_paper.toml);
- ``"dsc"``: seed 004's rotational DSC + ESO (plant_sim.autopilot.dsc_attitude; the kernel's mixer does
  the rotor saturation, with PX4's airmode/yaw handling, not eq. 64–65's ζ2).

Implementation and cost: the law is Python, run by ``Vehicle.advance`` every 1/attitude_controller_hz
(250 Hz default) on the true attitude and gyro (no IMU/EKF model on this path), and hands the kernel a
body torque (MODE_TORQUE), which the kernel mixes; the kernel is called once per period instead of
once per advance, so a fast trial runs a few times slower with a custom law.
"""

from __future__ import annotations

import math

import numpy as np


class CustomAttitude:
    def __init__(self, law, period_s: float) -> None:
        self.law = law
        self.period_s = period_s

    def reset(self) -> None:
        self.law.reset()

    def torque(self, q, w, q_d, dt: float, applied=None) -> np.ndarray:
        """``applied``: the body torque acting now (from the rotor thrusts: after ESC lag and mixer
        saturation), which the law's observer uses instead of its own last command."""
        q_d = np.asarray(q_d, float)
        n = float(np.linalg.norm(q_d))
        if not n > 1e-6:
            return np.zeros(3)
        if applied is not None and hasattr(self.law, "applied_torque"):
            self.law.applied_torque = np.asarray(applied, float)
        out = self.law.update(np.asarray(q, float), np.asarray(w, float), q_d / n, dt)
        tau = np.asarray(out[0] if isinstance(out, tuple) else out, float)
        return np.where(np.isfinite(tau), tau, 0.0)


ATTITUDE_CONTROLLERS = ("px4", "tsmc_gndob", "dsc")


def with_attitude_controller(params, name: str | None):
    """``params`` (plant_sim.params.VehicleParams) flying the onboard attitude law ``name`` (one of
    ATTITUDE_CONTROLLERS) instead of its file's ``[autopilot] attitude_controller``; None: unchanged."""
    if name is None or name == params.gains.attitude_controller:
        return params
    if name not in ATTITUDE_CONTROLLERS:
        raise ValueError(f"unknown attitude_controller {name!r} (one of {', '.join(ATTITUDE_CONTROLLERS)})")
    import dataclasses

    return dataclasses.replace(params, gains=dataclasses.replace(params.gains, attitude_controller=name))


def make_custom_attitude(params) -> CustomAttitude | None:
    g = params.gains
    kind = getattr(g, "attitude_controller", "px4")
    if kind == "px4":
        return None
    J = tuple(float(params.inertia[i][i]) for i in range(3))
    period = 1.0 / g.attitude_controller_hz
    if kind == "tsmc_gndob":
        from flightlaws.gndob_axes import GeneralizedNdob
        from flightlaws.tan_sliding import TanSlidingSurface
        from plant_sim.autopilot.tsmc_attitude import TsmcAttitudeController

        # reaching rate of s2 (1/s), beta3 = rate * 2 k_t2^2 / pi (beta3 is not printed). The paper trial's
        # 20 1/s is for a rigid body that takes the torque at once; here the torque comes through the ESCs'
        # first-order lag, so the rate is a quarter of their corner 1/tau (5 1/s for 50 ms), at most 20.
        # Measured on quad2kg_18in (tau = 50 ms): at 20 1/s a 30 deg roll step overshoots 32 %, with the
        # station's tsmc_gndob a 2.6 Hz oscillation grows from lift-off to a flip within 4 s (hover_wind:
        # ground contact at 10 s), and on the seed 002 spiral the first 30 deg command saturates the
        # rotors until the yaw gives way and the vehicle spins up (pi and tsmc_gndob fly away); at 5 1/s
        # the step does not overshoot and both trials fly.
        rate = min(20.0, 0.25 / max(float(params.esc_tau_up_s), 1e-3))
        surface = TanSlidingSurface(20.0, 1.0, 11, 13, rate * 2.0 * 30.0 ** 2 / math.pi, 1.0, 0.5, 30.0, 0.0)
        ndob = GeneralizedNdob(J, 10.0, 2.0, 0.7)
        return CustomAttitude(TsmcAttitudeController(J, surface, ndob), period)
    if kind == "dsc":
        from plant_sim.autopilot.dsc_attitude import DscAttitudeController

        law = DscAttitudeController(J, 20.0, 5.0, 0.01, 5.0, saturate=False)

        class _Dsc:
            applied_torque = None   # set by CustomAttitude.torque (the measured torque), forwarded to the ESO

            def reset(self_inner) -> None:
                law.reset()

            def update(self_inner, q, w, q_d, dt):
                law.applied_torque = self_inner.applied_torque
                tau, _, _ = law.update(q, w, q_d, 0.0, dt)
                return tau

        return CustomAttitude(_Dsc(), period)
    raise ValueError(f"unknown attitude_controller {kind!r}")
