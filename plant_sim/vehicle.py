"""SimVehicle: the simulated PX4 quadrotor's physics and onboard attitude control (no MAVLink, no modes).

One numba kernel (:func:`advance_kernel`) advances N physics steps of the whole model:
PX4-like attitude P → rate PID → quad-X mixer → ESC lag → thrust (P_V with battery voltage) →
rotor wrench + aerodynamic wrench (air-relative drag, rotor H-force, centre of pressure) → rigid
body on SE(3) with ground contact, plus the optional attitude ESO and the battery. The onboard
controllers run at the physics rate. The wind (and any scripted disturbance) for the chunk is
sampled beforehand (vectorized, block-cached); the mocap sensor is made in Python from a ring buffer
of the true states the kernel writes, and the onboard EKF2-like estimate is the truth now plus the
error of an error-state EKF2 + output-predictor model (plant_sim.ekf, its own small numba kernel). Speed: ≈ 1 µs per physics step,
≈ 300× real time at 1 kHz including a 50 Hz caller (bench/sim_speed.py).

Frames and units: world NED, body FRD, q = (w, x, y, z) body → world, SI units.
See docs/ARCHITECTURE.md (plant_sim section) for the API contract.
"""

from __future__ import annotations

import hashlib
import math
from collections import deque
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from plant_sim import battery as bat_mod
from plant_sim.aero import aero_wrench
from plant_sim.autopilot.attitude_control import attitude_rate_setpoint
from plant_sim.autopilot.attitude_eso import (ATTITUDE_OBSERVERS, OBSERVER_STATE, eso_gains, eso_torque_estimate,
                                             observer_update)
from plant_sim.autopilot.mixer import MIX_PITCH, MIX_ROLL, MIX_YAW, mix_quad_x
from plant_sim.autopilot.rate_control import limit_rate_setpoint, rate_pid
from plant_sim.battery import electrical_power, open_circuit_voltage, terminal_voltage
from plant_sim.dynamics import ground_contact, quat_to_rot, rotation_step, translation_step
from plant_sim.ekf import Ekf2ErrorModel
from plant_sim.mocap import Mocap
from plant_sim.params import MocapParams, VehicleParams
from quadcommon.geometry import GRAVITY
from plant_sim.rotors import (QUAD_X_SPIN, command_from_normalized_thrust, esc_alpha, esc_step,
                              rotor_positions_frd, rotor_wrench, thrust_from_command, voltage_scale)
from plant_sim.state import Estimate, MocapSample, TrueState, Truth
from plant_sim.wind import WindField

# ---- packed scalar parameters (index constants are compile-time constants in the kernel) ----
P_MASS, P_G, P_TMAX, P_TMIN_N, P_VREF, P_FAC, P_FAC_AP, P_KQ, P_A_UP, P_A_DOWN = range(10)
P_KH, P_CAP_AS, P_CELLS, P_CELL_FULL, P_CELL_EMPTY, P_RPACK, P_IND, P_EFF, P_AVI = range(10, 19)
P_YAW_W, P_A_DGYRO, P_A_YAWTQ, P_ESO_L1, P_ESO_L2, P_ESO_LIM, P_DRAIN = range(19, 26)
P_SCALE_R, P_SCALE_P, P_SCALE_Y, P_KFLAP = range(26, 30)
P_SIZE = 30
# gain rows
G_ATT_P, G_RATE_MAX, G_KP, G_KI, G_KD, G_KFF, G_INT_LIM = range(7)
# controller memory
C_INT, C_ACC, C_WPREV, C_YAWF, C_SATP, C_SATN, C_UMODEL = 0, 3, 6, 9, 10, 13, 16
C_SIZE = 20
# targets
T_MODE, T_Q, T_THR, T_RATES, T_YAWFF = 0, 1, 5, 6, 9
T_SIZE = 10
MODE_ATTITUDE, MODE_RATES = 0.0, 1.0
MODE_TORQUE = 2.0   # body torque (N·m in T_RATES) from an onboard custom attitude law (plant_sim.autopilot.custom_attitude)
# flags
F_ARMED, F_LANDED, F_ESO = 0, 1, 2
# battery state
B_CHARGE, B_V, B_I = 0, 1, 2
# kernel outputs
O_F, O_TAU, O_FSUM, O_TAUSUM, O_WSUM, O_ACC, O_T, O_ESO_TAU, O_W = 0, 3, 6, 9, 12, 15, 18, 22, 25
O_SIZE = 28
# the kernel's arguments packed into three arrays (one dispatch type check each instead of sixteen):
# the mutable state (1-D), the 1-D constants and the 2-D (·, 3) constants; the vehicle keeps views
S_X, S_U, S_CTRL, S_ESO = 0, 13, 17, 17 + C_SIZE
S_BAT = S_ESO + OBSERVER_STATE
S_TGT = S_BAT + 3
S_FLG = S_TGT + T_SIZE
S_SIZE = S_FLG + 3
K_P, K_SPIN, K_DLIN, K_DQUAD, K_COP = 0, P_SIZE, P_SIZE + 4, P_SIZE + 7, P_SIZE + 10
K_SIZE = P_SIZE + 13
M_G, M_J, M_JINV, M_POS = 0, 7, 10, 13      # rows of the (·, 3) block: gains, J, J⁻¹, rotor positions
M_ROWS = 17


@njit(cache=True)
def advance_kernel(n, h, S, K, M, wind, ext, ring, ring_pos, out):
    """Advance the full vehicle model by n physics steps of h seconds: :func:`advance_steps` on the
    packed arrays (S: state, K: 1-D constants, M: (·, 3) constants; layouts S_*, K_*, M_*)."""
    advance_steps(n, h, S[S_X:S_X + 13], S[S_U:S_U + 4], S[S_CTRL:S_CTRL + C_SIZE],
                  S[S_ESO:S_ESO + OBSERVER_STATE], S[S_BAT:S_BAT + 3], S[S_TGT:S_TGT + T_SIZE],
                  S[S_FLG:S_FLG + 3], K[K_P:K_P + P_SIZE], M[M_G:M_G + 7], M[M_J:M_J + 3], M[M_JINV:M_JINV + 3],
                  M[M_POS:M_POS + 4], K[K_SPIN:K_SPIN + 4], K[K_DLIN:K_DLIN + 3], K[K_DQUAD:K_DQUAD + 3],
                  K[K_COP:K_COP + 3], wind, ext, ring, ring_pos, out)


@njit(cache=True)
def advance_steps(n, h, x, u, ctrl, eso, bat, targets, flags, P, G, J, Jinv, pos, spin, drag_lin, drag_quad,
                  cop, wind, ext, ring, ring_pos, out):
    """Advance the full vehicle model by n physics steps of h seconds (all arrays updated in place).

    wind: (n, 3) NED m/s at the start of each step; ring: (N, 13) history, row (ring_pos + k) % N
    receives the state after step k. ext: (n, 6) extra disturbance per step, force NED (N) then
    torque FRD (N·m).
    out: truth/diagnostics (see O_* indices; sums accumulate).
    """
    R = np.empty((3, 3))
    T = np.empty(4)
    Tm = np.empty(4)
    tm = np.empty(4)
    ucmd = np.zeros(4)
    tau_n = np.zeros(3)
    acc = np.empty(3)
    satp = ctrl[C_SATP:C_SATP + 3]
    satn = ctrl[C_SATN:C_SATN + 3]
    integ = ctrl[C_INT:C_INT + 3]
    m = P[P_MASS]
    tmax = P[P_TMAX]
    nring = ring.shape[0]
    for k in range(n):
        quat_to_rot(x[6], x[7], x[8], x[9], R)
        vs = voltage_scale(bat[B_V], P[P_VREF])
        armed = flags[F_ARMED] != 0.0
        landed = flags[F_LANDED] != 0.0
        # measured angular acceleration: filtered derivative of the gyro (PX4 IMU_DGYRO_CUTOFF)
        for i in range(3):
            raw = (x[10 + i] - ctrl[C_WPREV + i]) / h
            ctrl[C_ACC + i] += P[P_A_DGYRO] * (raw - ctrl[C_ACC + i])
            ctrl[C_WPREV + i] = x[10 + i]
            acc[i] = ctrl[C_ACC + i]
        if armed and targets[T_MODE] == MODE_TORQUE:
            # a custom onboard attitude law (seed 002 / 004) gave the body torque: PX4's rate loop is bypassed
            vsafe = vs if vs > 1e-6 else 1e-6
            tau_n[0] = targets[T_RATES] / (P[P_SCALE_R] * vsafe)
            tau_n[1] = targets[T_RATES + 1] / (P[P_SCALE_P] * vsafe)
            tau_n[2] = targets[T_RATES + 2] / (P[P_SCALE_Y] * vsafe)
            mix_quad_x(targets[T_THR], tau_n[0], tau_n[1], tau_n[2], P[P_TMIN_N], 1.0, tm, satp, satn)
            for i in range(4):
                ucmd[i] = command_from_normalized_thrust(tm[i], P[P_FAC_AP])
        elif armed:
            if targets[T_MODE] == MODE_ATTITUDE:
                sp_p, sp_q, sp_r = attitude_rate_setpoint(
                    x[6], x[7], x[8], x[9], targets[T_Q], targets[T_Q + 1], targets[T_Q + 2], targets[T_Q + 3],
                    targets[T_YAWFF], G[G_ATT_P], P[P_YAW_W], G[G_RATE_MAX])
                # a body-rate feed-forward joins before PX4's MC_*RATE_MAX limit, not after it
                sp_p, sp_q, sp_r = limit_rate_setpoint(sp_p + targets[T_RATES], sp_q + targets[T_RATES + 1],
                                                       sp_r + targets[T_RATES + 2], G[G_RATE_MAX])
            else:
                sp_p, sp_q, sp_r = limit_rate_setpoint(targets[T_RATES], targets[T_RATES + 1],
                                                       targets[T_RATES + 2], G[G_RATE_MAX])
            rate_pid(x[10], x[11], x[12], sp_p, sp_q, sp_r, acc, integ, satp, satn, landed, h,
                     G[G_KP], G[G_KI], G[G_KD], G[G_KFF], G[G_INT_LIM], tau_n)
            ctrl[C_YAWF] += P[P_A_YAWTQ] * (tau_n[2] - ctrl[C_YAWF])  # MC_YAW_TQ_CUTOFF low-pass
            tau_n[2] = ctrl[C_YAWF]
            if flags[F_ESO] != 0.0 and vs > 0.0:
                # seed 003 Table V: subtract the estimated torque disturbance (u_d = −τ̂_d)
                ex, ey, ez = eso_torque_estimate(eso, J)
                lim = P[P_ESO_LIM]
                ex = min(max(ex, -lim), lim)
                ey = min(max(ey, -lim), lim)
                ez = min(max(ez, -lim), lim)
                tau_n[0] -= ex / (P[P_SCALE_R] * vs)
                tau_n[1] -= ey / (P[P_SCALE_P] * vs)
                tau_n[2] -= ez / (P[P_SCALE_Y] * vs)
            mix_quad_x(targets[T_THR], tau_n[0], tau_n[1], tau_n[2], P[P_TMIN_N], 1.0, tm, satp, satn)
            for i in range(4):
                ucmd[i] = command_from_normalized_thrust(tm[i], P[P_FAC_AP])
        else:
            for i in range(4):
                ucmd[i] = 0.0
            for i in range(3):
                integ[i] = 0.0
                satp[i] = 0.0
                satn[i] = 0.0
            ctrl[C_YAWF] = 0.0
        # ESC/motor lag (exact discretization) and thrust (seed 003 Assumption 1, P_V)
        for i in range(4):
            u[i] = esc_step(u[i], ucmd[i], P[P_A_UP], P[P_A_DOWN])
            T[i] = thrust_from_command(u[i], vs, tmax, P[P_FAC])
            ctrl[C_UMODEL + i] = esc_step(ctrl[C_UMODEL + i], ucmd[i], P[P_A_UP], P[P_A_DOWN])
            Tm[i] = thrust_from_command(ctrl[C_UMODEL + i], vs, tmax, P[P_FAC_AP])
        fz_b, rtx, rty, rtz = rotor_wrench(T, pos, spin, P[P_KQ])
        # aerodynamics on the air-relative velocity (seed 003 eq. 4: F_drag(v, v_wind))
        fax, fay, faz, tax, tay, taz = aero_wrench(R, x[3] - wind[k, 0], x[4] - wind[k, 1], x[5] - wind[k, 2],
                                                   T, drag_lin, drag_quad, P[P_KH], tmax, cop, P[P_KFLAP])
        fax += ext[k, 0]
        fay += ext[k, 1]
        faz += ext[k, 2]
        tax += ext[k, 3]
        tay += ext[k, 4]
        taz += ext[k, 5]
        fx = R[0, 2] * fz_b + fax
        fy = R[1, 2] * fz_b + fay
        fz = R[2, 2] * fz_b + faz + m * P[P_G]
        # attitude torque observer (flags[F_ESO] = its ATTITUDE_OBSERVERS code): measured rates + the
        # torque the autopilot expects from its commands
        if flags[F_ESO] != 0.0 and armed:
            _, mtx, mty, mtz = rotor_wrench(Tm, pos, spin, P[P_KQ])
            observer_update(int(flags[F_ESO]), eso, x[10], x[11], x[12], mtx, mty, mtz, J, Jinv,
                            P[P_ESO_L1], P[P_ESO_L2], h)
        # battery: load power → terminal voltage (sag) → charge drawn
        p_el = electrical_power(T, P[P_IND], P[P_EFF], P[P_AVI])
        emf = open_circuit_voltage(bat[B_CHARGE], P[P_CAP_AS], P[P_CELLS], P[P_CELL_FULL], P[P_CELL_EMPTY])
        v_term = terminal_voltage(emf, P[P_RPACK], p_el)
        bat[B_V] = v_term
        bat[B_I] = p_el / v_term if v_term > 0.0 else 0.0
        if P[P_DRAIN] != 0.0:
            bat[B_CHARGE] += bat[B_I] * h
        # rigid body + ground contact
        on_ground = landed
        if on_ground:
            on_ground = ground_contact(x, True, fz)
        if not on_ground:
            translation_step(x, fx / m, fy / m, fz / m, h)
            rotation_step(x, rtx + tax, rty + tay, rtz + taz, J, Jinv, h)
            on_ground = ground_contact(x, False, fz)
        flags[F_LANDED] = 1.0 if on_ground else 0.0
        # ground truth and history
        out[O_F], out[O_F + 1], out[O_F + 2] = fax, fay, faz
        out[O_TAU], out[O_TAU + 1], out[O_TAU + 2] = tax, tay, taz
        out[O_FSUM] += fax
        out[O_FSUM + 1] += fay
        out[O_FSUM + 2] += faz
        out[O_TAUSUM] += tax
        out[O_TAUSUM + 1] += tay
        out[O_TAUSUM + 2] += taz
        out[O_WSUM] += wind[k, 0]
        out[O_WSUM + 1] += wind[k, 1]
        out[O_WSUM + 2] += wind[k, 2]
        if on_ground:
            out[O_ACC], out[O_ACC + 1], out[O_ACC + 2] = 0.0, 0.0, 0.0
        else:
            out[O_ACC], out[O_ACC + 1], out[O_ACC + 2] = fx / m, fy / m, fz / m
        row = (ring_pos + k) % nring
        for i in range(13):
            ring[row, i] = x[i]
    for i in range(4):
        out[O_T + i] = T[i]
    if n > 0:
        out[O_W], out[O_W + 1], out[O_W + 2] = wind[n - 1, 0], wind[n - 1, 1], wind[n - 1, 2]
    ex, ey, ez = eso_torque_estimate(eso, J)
    out[O_ESO_TAU], out[O_ESO_TAU + 1], out[O_ESO_TAU + 2] = ex, ey, ez


# ---------------------------------------------------------------------------------------------
# numba's on-disk cache keys a function on its own file only; the kernel inlines functions from
# the other plant_sim modules, so drop the whole plant_sim cache when any of their sources change.
_KERNEL_SOURCES = ("vehicle.py", "dynamics.py", "rotors.py", "aero.py", "battery.py",
                   "autopilot/attitude_control.py", "autopilot/rate_control.py", "autopilot/mixer.py",
                   "autopilot/attitude_eso.py")


def _invalidate_stale_kernel_cache() -> None:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _KERNEL_SOURCES:
        try:
            digest.update((here / name).read_bytes())
        except OSError:
            return
    stamp_dir = here / "__pycache__"
    stamp = stamp_dir / "kernel_sources.sha256"
    value = digest.hexdigest()
    try:
        if stamp.is_file() and stamp.read_text().strip() == value:
            return
        for folder in (here / "__pycache__", here / "autopilot" / "__pycache__"):
            if folder.is_dir():
                for f in list(folder.glob("*.nbi")) + list(folder.glob("*.nbc")):
                    f.unlink(missing_ok=True)
        stamp_dir.mkdir(exist_ok=True)
        stamp.write_text(value)
    except OSError:
        pass  # read-only install: numba's own checks still apply


_invalidate_stale_kernel_cache()


class RecordSample(NamedTuple):
    """One per-tick sample for a trial recorder (:meth:`SimVehicle.record_sample`): true position
    (m, NED), velocity (m/s, NED), attitude q (w, x, y, z, body FRD → NED), rotor thrusts (N, PX4
    order), landed, and at the last physics step the disturbance force (N, NED), torque (N·m, FRD)
    and wind (m/s, NED)."""

    position_ned: np.ndarray
    velocity_ned: np.ndarray
    q_wxyz: np.ndarray
    rotor_thrust_N: np.ndarray
    landed: bool
    force_dist_ned_N: np.ndarray
    torque_dist_frd_Nm: np.ndarray
    wind_ned: np.ndarray


def _finite(values, n: int) -> list[float] | None:
    """``values`` as n finite Python floats, or None (wrong length, not numbers, NaN/inf)."""
    if isinstance(values, (str, bytes)):
        return None
    try:
        out = [float(c) for c in values]
    except (TypeError, ValueError):
        return None
    if len(out) != n:
        return None
    for c in out:
        if not math.isfinite(c):
            return None
    return out


class SimVehicle:
    """The simulated quadrotor: physics + onboard PX4-like attitude/rate control.

    ``params``: vehicle; ``wind``: a WindField (None = still air); ``seed``: sensor noise seed;
    ``rate_hz``: physics rate (1 kHz default; the onboard controllers run every physics step);
    ``attitude_eso``: the seed 003 Table V torque-disturbance observer on (switchable later via the
    ``attitude_eso`` property); ``attitude_observer``: a torque observer by name
    (autopilot/attitude_eso.py ATTITUDE_OBSERVERS: "eso", "ndo"/"reso", "ftndo", "fxtndo", "ftsdo",
    "none"; None: "eso" if ``attitude_eso`` else the vehicle file's ``[autopilot] attitude_observer``;
    switchable via the ``attitude_observer`` property); ``battery_drain``: False holds the state of charge constant;
    ``mocap``: overrides the vehicle file's MocapParams.
    """

    CHUNK_S = 0.5  # longest kernel call (s): bounds the ring buffer size

    def __init__(self, params: VehicleParams, wind: WindField | None = None, seed: int = 0,
                 rate_hz: float = 1000.0, attitude_eso: bool = False, battery_drain: bool = True,
                 mocap: MocapParams | None = None, attitude_observer: str | None = None) -> None:
        if not (math.isfinite(rate_hz) and 50.0 <= rate_hz <= 20000.0):
            raise ValueError(f"rate_hz must be in [50, 20000] Hz (got {rate_hz})")
        self.params = params
        self.wind = wind
        self.seed = int(seed)
        self.rate_hz = float(rate_hz)
        self.h = 1.0 / self.rate_hz
        self.battery_drain = bool(battery_drain)
        self.mocap_params = mocap if mocap is not None else params.mocap
        self._chunk = max(1, int(round(self.CHUNK_S * self.rate_hz)))
        self._ring = np.zeros((self._chunk + 16, 13))
        self._pack_constants()
        if attitude_observer is None:
            attitude_observer = "eso" if attitude_eso else params.gains.attitude_observer
        self._observer = self._observer_code(attitude_observer)
        from plant_sim.autopilot.custom_attitude import make_custom_attitude
        self._custom_att = make_custom_attitude(params)   # None: PX4's attitude + rate control
        self.reset()

    # ---------------------------------------------------------------- setup
    def _pack_constants(self) -> None:
        p, g = self.params, self.params.gains
        K = self._K = np.zeros(K_SIZE)
        M = self._M = np.zeros((M_ROWS, 3))
        M[M_POS:M_POS + 4] = rotor_positions_frd(p.arm_length_m)
        self._pos = M[M_POS:M_POS + 4]
        K[K_SPIN:K_SPIN + 4] = QUAD_X_SPIN
        self._spin = K[K_SPIN:K_SPIN + 4]
        M[M_J:M_J + 3] = p.inertia_matrix
        self._J = M[M_J:M_J + 3]
        M[M_JINV:M_JINV + 3] = np.linalg.inv(self._J)
        self._Jinv = M[M_JINV:M_JINV + 3]
        K[K_DLIN:K_DLIN + 3] = np.array(p.drag_linear_Ns_per_m, dtype=float)
        self._drag_lin = K[K_DLIN:K_DLIN + 3]
        K[K_DQUAD:K_DQUAD + 3] = np.array(p.drag_quadratic_Ns2_per_m2, dtype=float)
        self._drag_quad = K[K_DQUAD:K_DQUAD + 3]
        K[K_COP:K_COP + 3] = np.array(p.cop_offset_m, dtype=float)
        self._cop = K[K_COP:K_COP + 3]
        l1, l2 = eso_gains(g.eso_bandwidth_hz)
        P = K[K_P:K_P + P_SIZE]
        P[P_MASS] = p.mass_kg
        P[P_G] = GRAVITY
        P[P_TMAX] = p.max_thrust_N
        P[P_TMIN_N] = p.min_thrust_N / p.max_thrust_N
        P[P_VREF] = p.v_ref_V
        P[P_FAC] = p.thrust_quadratic_factor
        P[P_FAC_AP] = g.thr_mdl_fac
        P[P_KQ] = p.torque_coeff_m
        P[P_A_UP] = esc_alpha(self.h, p.esc_tau_up_s)
        P[P_A_DOWN] = esc_alpha(self.h, p.esc_tau_down_s)
        P[P_KH] = p.rotor_drag_coeff_Ns_per_m
        P[P_KFLAP] = p.rotor_flap_moment_coeff_Nm_per_mps
        P[P_CAP_AS] = p.battery_capacity_Ah * 3600.0
        P[P_CELLS] = p.battery_cells
        P[P_CELL_FULL] = p.cell_full_V
        P[P_CELL_EMPTY] = p.cell_empty_V
        P[P_RPACK] = p.cell_resistance_ohm * p.battery_cells
        P[P_IND] = bat_mod.induced_power_coeff(p.air_density_kgpm3, p.rotor_radius_m)
        P[P_EFF] = p.power_efficiency
        P[P_AVI] = p.avionics_power_W
        P[P_YAW_W] = g.yaw_weight
        P[P_A_DGYRO] = 1.0 - math.exp(-2.0 * math.pi * g.dgyro_cutoff_hz * self.h)
        P[P_A_YAWTQ] = 1.0 - math.exp(-2.0 * math.pi * g.yaw_torque_cutoff_hz * self.h)
        P[P_ESO_L1], P[P_ESO_L2] = l1, l2
        P[P_ESO_LIM] = g.eso_torque_limit_Nm
        P[P_DRAIN] = 1.0 if self.battery_drain else 0.0
        # physical torque (N·m) per unit normalized torque at full voltage scale, per axis
        P[P_SCALE_R] = float(np.sum(MIX_ROLL * -self._pos[:, 1])) * p.max_thrust_N
        P[P_SCALE_P] = float(np.sum(MIX_PITCH * self._pos[:, 0])) * p.max_thrust_N
        P[P_SCALE_Y] = float(np.sum(MIX_YAW * self._spin)) * p.torque_coeff_m * p.max_thrust_N
        if P[P_SCALE_Y] <= 0.0:
            P[P_SCALE_Y] = 1e-9
        self._P = P
        self._P_list = P.tolist()  # plain floats for Python-side formulas (physical constants only)
        G = M[M_G:M_G + 7]
        G[G_ATT_P] = g.att_p
        G[G_RATE_MAX] = g.rate_max_rad_s
        G[G_KFF] = np.array(g.rate_ff)
        G[G_INT_LIM] = g.rate_int_lim
        self._G = G
        self._rate_gains = {"p": np.array(g.rate_p, dtype=float), "i": np.array(g.rate_i, dtype=float),
                            "d": np.array(g.rate_d, dtype=float), "k": np.array(g.rate_k, dtype=float)}
        self._apply_rate_gains()
        self._yaw_tq_cutoff_hz = g.yaw_torque_cutoff_hz

    def reset(self, position_ned=(0.0, 0.0, 0.0), yaw: float = 0.0, hovering: bool = False) -> None:
        """Put the vehicle at ``position_ned`` (m) with heading ``yaw`` (rad), level and at rest.

        Default: on the ground (z is clamped to ≤ 0), disarmed, motors stopped, full battery.
        ``hovering=True``: armed, motors already at the equilibrium command, attitude target level at
        ``yaw`` with the hover thrust — a vehicle in steady hover at that point (for trials/tests).
        """
        pos = _finite(position_ned, 3)
        if pos is None:
            raise ValueError(f"position_ned must be 3 finite numbers (got {position_ned!r})")
        try:
            yaw = float(yaw)
        except (TypeError, ValueError):
            raise ValueError(f"yaw must be a number in rad (got {yaw!r})") from None
        yaw = yaw if math.isfinite(yaw) else 0.0
        self._step = 0
        self.t = 0.0   # simulated time, s (= _step · h; a plain attribute: every clock read in a trial is this)
        self._t_requested = 0.0
        S = self._S = np.zeros(S_SIZE)   # the kernel's state block; the attributes below are views of it
        self.x = S[S_X:S_X + 13]
        self.x[0:3] = pos
        self.x[2] = min(self.x[2], 0.0)
        self.x[6] = math.cos(0.5 * yaw)
        self.x[9] = math.sin(0.5 * yaw)
        self.u = S[S_U:S_U + 4]
        self.ctrl = S[S_CTRL:S_CTRL + C_SIZE]
        self.eso = S[S_ESO:S_ESO + OBSERVER_STATE]
        self._restart_observer()
        self.bat = S[S_BAT:S_BAT + 3]
        self.targets = S[S_TGT:S_TGT + T_SIZE]
        self.targets[T_Q:T_Q + 4] = self.x[6:10]
        self.flags = S[S_FLG:S_FLG + 3]
        self.flags[F_ESO] = float(self._observer)
        self.flags[F_LANDED] = 1.0 if self.x[2] >= 0.0 else 0.0
        self._out = np.zeros(O_SIZE)
        self._ext = np.zeros(6)          # constant part: force NED (N), torque FRD (N·m)
        self._ext_fields: tuple = (None, None)
        self._ext_block = np.zeros((self._chunk, 6))
        self._ext_block_valid = True     # _ext_block rows all equal _ext (no field parts)
        self._steps_in_last_advance = 0
        emf = self._emf()
        self.bat[B_V] = bat_mod.terminal_voltage(emf, self._P[P_RPACK], self.params.avionics_power_W)
        self.bat[B_I] = self.params.avionics_power_W / self.bat[B_V]
        self._ring[:] = self.x
        self._ring_pos = 0
        self._history_steps = 0
        self._rng_mocap = np.random.default_rng(np.random.SeedSequence([self.seed, 1]))
        self._rng_est = np.random.default_rng(np.random.SeedSequence([self.seed, 2]))
        self._ekf = Ekf2ErrorModel(self.mocap_params, self._rng_est)
        self._mocap = Mocap(self.mocap_params, self._rng_mocap,
                            clock_rng=np.random.default_rng(np.random.SeedSequence([self.seed, 3])))
        self._mocap.reset(0.0)
        self._mocap_ready: deque[MocapSample] = deque(maxlen=4096)
        if self.wind is not None:
            self.wind.reset()
        self._wind_start = -1
        self._wind_len = 0
        if hovering:
            t_eq, u_eq, v_eq, i_eq = self._equilibrium()
            self.flags[F_ARMED] = 1.0
            self.flags[F_LANDED] = 0.0
            self.u[:] = u_eq
            self.ctrl[C_UMODEL:C_UMODEL + 4] = u_eq
            self.targets[T_THR] = t_eq
            self.bat[B_V], self.bat[B_I] = v_eq, i_eq
        self._capture_mocap_now()

    # ---------------------------------------------------------------- commands
    @property
    def armed(self) -> bool:
        return self.flags[F_ARMED] != 0.0

    def set_armed(self, armed: bool) -> None:
        """Arm (motors spin at idle / follow the setpoint) or disarm (motor commands go to zero)."""
        armed = bool(armed)
        if armed and not self.armed:
            self.ctrl[C_INT:C_INT + 3] = 0.0
            self.ctrl[C_YAWF] = 0.0
            self._restart_observer()
        self.flags[F_ARMED] = 1.0 if armed else 0.0

    def set_attitude_target(self, q_wxyz, thrust_norm: float, body_rates_frd=None, yaw_rate_ff: float = 0.0) -> bool:
        """Track attitude ``q_wxyz`` (body → NED) with normalized collective thrust 0..1.

        ``body_rates_frd`` (rad/s), if given, is added as a rate feed-forward (NaN axes count as 0);
        ``yaw_rate_ff`` (rad/s) is a feed-forward about the world z axis (PX4's yaw_sp_move_rate).
        Non-unit quaternions are normalized; NaN/zero quaternions or NaN thrust are ignored
        (returns False, the previous target stays). Thrust is clamped to [0, 1].
        """
        q = _finite(q_wxyz, 4)
        thrust = float(thrust_norm) if isinstance(thrust_norm, (int, float, np.floating)) else math.nan
        if q is None or not math.isfinite(thrust):
            return False
        n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        if n < 1e-6:
            return False
        if q[0] < 0:
            n = -n
        q = [c / n for c in q]
        ff = [0.0, 0.0, 0.0]
        if body_rates_frd is not None:
            try:
                ff = [float(c) for c in body_rates_frd]
            except (TypeError, ValueError):
                return False
            if len(ff) != 3:
                return False
            ff = [c if math.isfinite(c) else 0.0 for c in ff]
        try:
            yff = float(yaw_rate_ff) if yaw_rate_ff is not None else 0.0
        except (TypeError, ValueError):
            return False
        if not math.isfinite(yff):
            yff = 0.0
        # one array write for the whole row (T_MODE, T_Q…, T_THR, T_RATES…, T_YAWFF are 0..9 in order)
        self.targets[T_MODE:T_YAWFF + 1] = [MODE_ATTITUDE, *q, min(max(thrust, 0.0), 1.0), *ff, yff]
        return True

    def set_rate_target(self, rates_frd, thrust_norm: float) -> bool:
        """Track body rates (FRD, rad/s) with normalized collective thrust 0..1 (acro-like).

        NaN input is ignored (returns False); thrust is clamped to [0, 1].
        """
        r = _finite(rates_frd, 3)
        thrust = float(thrust_norm) if isinstance(thrust_norm, (int, float, np.floating)) else math.nan
        if r is None or not math.isfinite(thrust):
            return False
        self.targets[T_MODE] = MODE_RATES
        self.targets[T_RATES:T_RATES + 3] = r
        self.targets[T_THR] = min(max(thrust, 0.0), 1.0)
        self.targets[T_YAWFF] = 0.0
        return True

    @staticmethod
    def _observer_code(name: str) -> int:
        if name not in ATTITUDE_OBSERVERS:
            raise ValueError(f"unknown attitude observer {name!r} (known: {', '.join(ATTITUDE_OBSERVERS)})")
        return ATTITUDE_OBSERVERS[name]

    def _restart_observer(self) -> None:
        """Observer state at rest on the current rates: no disturbance estimated yet."""
        self.eso[:] = 0.0
        if self._observer == 1:
            self.eso[:3] = self.x[10:13]
        elif self._observer == 2 or self._observer == 3:
            w = math.sqrt(self._P[P_ESO_L2])
            self.eso[:3] = -w * self.x[10:13]        # z = d̂ − L ω with d̂ = 0
        elif self._observer == 4:
            self.eso[:3] = self.x[10:13]
        elif self._observer == 5:
            self.eso[9] = math.nan                   # no previous 50 Hz sample yet

    @property
    def _eso_on(self) -> bool:
        return self._observer != 0

    @property
    def attitude_eso(self) -> bool:
        """Whether an onboard torque observer is rejecting torque disturbances (True sets the ESO)."""
        return self._observer != 0

    @attitude_eso.setter
    def attitude_eso(self, on: bool) -> None:
        self.attitude_observer = "eso" if on else "none"

    @property
    def attitude_observer(self) -> str:
        """The onboard torque observer's name ("none" when off)."""
        for name, code in ATTITUDE_OBSERVERS.items():
            if code == self._observer:
                return name
        return "none"

    @attitude_observer.setter
    def attitude_observer(self, name: str) -> None:
        code = self._observer_code(name)
        if code != self._observer:
            self._observer = code
            self._restart_observer()
        self.flags[F_ESO] = float(code)

    def set_external_disturbance(self, force_ned_N=(0.0, 0.0, 0.0), torque_frd_Nm=(0.0, 0.0, 0.0)) -> bool:
        """Apply an extra force (world NED, N) and torque (body FRD, N·m) from now on.

        Each argument is either a constant 3-vector (seed 004's d_ξ, d_η) or a time field with
        ``sample(t) -> (n, 3)`` — any :class:`plant_sim.wind.WindField` read as N or N·m instead of
        m/s, e.g. ``SumOfSines`` for seed 000's disturbances or seed 002's d₁, d₂ (simulated time t).
        Included in ``truth``. Invalid input is ignored (returns False); ``reset()`` clears it.
        """
        parts = []
        for value in (force_ned_N, torque_frd_Nm):
            if hasattr(value, "sample"):
                parts.append((value, [0.0, 0.0, 0.0]))
                continue
            vec = _finite(value, 3)
            if vec is None:
                return False
            parts.append((None, vec))
        (ff, fv), (tf, tv) = parts
        self._ext[0:3] = fv
        self._ext[3:6] = tv
        self._ext_fields = (ff, tf)
        self._ext_block_valid = False
        return True

    def _ext_samples(self, step0: int, n: int) -> np.ndarray:
        """(n, 6) extra force/torque at the starts of the next n physics steps."""
        block = self._ext_block[:n]
        ff, tf = self._ext_fields
        if ff is None and tf is None:
            if not self._ext_block_valid:  # constant disturbance: the block is refilled only when it changes
                self._ext_block[:] = self._ext
                self._ext_block_valid = True
            return block
        block[:] = self._ext
        self._ext_block_valid = False
        times = (step0 + np.arange(n)) * self.h
        for field, cols in ((ff, slice(0, 3)), (tf, slice(3, 6))):
            if field is not None:
                vals = np.asarray(field.sample(times), dtype=float).reshape(n, 3)
                block[:, cols] = np.nan_to_num(vals, nan=0.0, posinf=0.0, neginf=0.0)
        return block

    # PX4 parameter name → (array, row/index, column or None, scale from the PX4 unit to SI)
    def _param_slots(self) -> dict[str, tuple[np.ndarray, int, int | None, float]]:
        deg = math.pi / 180.0
        G, P = self._G, self._P
        slots: dict[str, tuple[np.ndarray, int, int | None, float]] = {
            "MC_ROLL_P": (G, G_ATT_P, 0, 1.0), "MC_PITCH_P": (G, G_ATT_P, 1, 1.0), "MC_YAW_P": (G, G_ATT_P, 2, 1.0),
            "MC_YAW_WEIGHT": (P, P_YAW_W, None, 1.0),
            "MC_ROLLRATE_MAX": (G, G_RATE_MAX, 0, deg), "MC_PITCHRATE_MAX": (G, G_RATE_MAX, 1, deg),
            "MC_YAWRATE_MAX": (G, G_RATE_MAX, 2, deg),
            "MC_RR_INT_LIM": (G, G_INT_LIM, 0, 1.0), "MC_PR_INT_LIM": (G, G_INT_LIM, 1, 1.0),
            "MC_YR_INT_LIM": (G, G_INT_LIM, 2, 1.0),
        }
        for axis, prefix in enumerate(("MC_ROLLRATE", "MC_PITCHRATE", "MC_YAWRATE")):
            slots[f"{prefix}_FF"] = (G, G_KFF, axis, 1.0)
        return slots

    def px4_params(self) -> dict[str, float]:
        """Current onboard controller parameters by PX4 name (PX4 units: deg/s for *RATE_MAX)."""
        out = {}
        for name, (arr, row, col, scale) in self._param_slots().items():
            value = arr[row] if col is None else arr[row, col]
            out[name] = float(value) / scale
        for axis, prefix in enumerate(("MC_ROLLRATE", "MC_PITCHRATE", "MC_YAWRATE")):
            for suffix, key in (("P", "p"), ("I", "i"), ("D", "d"), ("K", "k")):
                out[f"{prefix}_{suffix}"] = float(self._rate_gains[key][axis])
        out["MC_YAW_TQ_CUTOFF"] = self._yaw_tq_cutoff_hz
        return out

    def set_param(self, name: str, value: float) -> bool:
        """Change one onboard controller parameter by its PX4 name (MC_ROLL_P, MC_ROLLRATE_P, ...).

        Returns False (and changes nothing) for an unknown name or a non-finite/negative value.
        Rate gains follow PX4: effective P/I/D = MC_*RATE_K × MC_*RATE_P/I/D.
        """
        try:
            value = float(value)
        except (TypeError, ValueError):
            return False
        if not math.isfinite(value) or value < 0.0:
            return False
        slots = self._param_slots()
        if name in slots:
            arr, row, col, scale = slots[name]
            if name == "MC_YAW_WEIGHT" and value > 1.0:
                return False
            if name.endswith("RATE_MAX") and value <= 0.0:
                return False
            if col is None:
                arr[row] = value * scale
            else:
                arr[row, col] = value * scale
            return True
        for axis, prefix in enumerate(("MC_ROLLRATE", "MC_PITCHRATE", "MC_YAWRATE")):
            for suffix, key in (("P", "p"), ("I", "i"), ("D", "d"), ("K", "k")):
                if name == f"{prefix}_{suffix}":
                    if key == "k" and value <= 0.0:
                        return False
                    self._rate_gains[key][axis] = value
                    self._apply_rate_gains()
                    return True
        if name == "MC_YAW_TQ_CUTOFF" and value > 0.0:
            self._yaw_tq_cutoff_hz = value
            self._P[P_A_YAWTQ] = 1.0 - math.exp(-2.0 * math.pi * value * self.h)
            return True
        return False

    def _apply_rate_gains(self) -> None:
        g = self._rate_gains
        self._G[G_KP] = g["k"] * g["p"]
        self._G[G_KI] = g["k"] * g["i"]
        self._G[G_KD] = g["k"] * g["d"]

    def set_fans(self, on: bool) -> bool:
        """Switch the wind field's fan schedules on/off now (live toggle); False if there are none."""
        return self.wind.set_fans(on, self.t) if self.wind is not None else False

    # ---------------------------------------------------------------- stepping
    def advance(self, dt: float) -> None:
        """Integrate ``dt`` seconds (rounded to whole physics steps; fractions carry over).

        With a custom onboard attitude law (``[autopilot] attitude_controller``, not "px4") and an
        attitude target, the law runs in Python every 1/attitude_controller_hz s on the true attitude and
        gyro and hands the kernel a body torque (MODE_TORQUE); the rest of the model is unchanged."""
        law = self._custom_att
        if law is not None and (self.flags[F_LANDED] != 0.0 or not self.armed):
            # on the ground PX4's loop (integrators held while landed) flies the take-off: the law's
            # observer would integrate the ground reaction torque (measured: a flip at lift-off)
            law.reset()
            if self.targets[T_MODE] == MODE_TORQUE:
                self.targets[T_MODE] = MODE_ATTITUDE
                self.targets[T_RATES:T_RATES + 3] = 0.0
            self._advance_physics(dt)
            return
        if law is None or self.targets[T_MODE] not in (MODE_ATTITUDE, MODE_TORQUE):
            if law is not None and self.targets[T_MODE] == MODE_RATES:
                law.reset()
            self._advance_physics(dt)
            return
        try:
            left = float(dt)
        except (TypeError, ValueError):
            return
        if not (left > 0.0 and math.isfinite(left)):
            return
        while left > 1e-12:
            piece = min(left, law.period_s)
            x = self.x
            T = self._out[O_T:O_T + 4]            # the rotor thrusts now (ESC telemetry): the torque that acts
            applied = np.array([-float(self._pos[:, 1] @ T), float(self._pos[:, 0] @ T),
                                float(self._spin @ T) * self.params.torque_coeff_m])
            tau = law.torque(x[6:10], x[10:13], self.targets[T_Q:T_Q + 4], law.period_s, applied)
            self.targets[T_MODE] = MODE_TORQUE
            self.targets[T_RATES:T_RATES + 3] = tau
            self._advance_physics(piece)
            left -= piece

    def _advance_physics(self, dt: float) -> None:
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            return
        if not (dt > 0.0 and math.isfinite(dt)):
            return
        self._t_requested += dt
        n_total = int(round(self._t_requested * self.rate_hz)) - self._step
        if n_total <= 0:
            return
        out = self._out
        out[O_FSUM:O_WSUM + 3] = 0.0
        steps_done = 0
        ring = self._ring
        nring = ring.shape[0]
        h = self.h
        rate = self.rate_hz
        mocap = self._mocap
        wind_field = self.wind
        chunk = self._chunk
        S, K, M = self._S, self._K, self._M   # the kernel's packed state and constants (updated in place)
        while n_total > 0:
            n = n_total if n_total < chunk else chunk
            step0 = self._step
            wind = self._wind_samples(step0, n) if wind_field is not None else self._zero_wind(n)
            ring_pos = self._ring_pos
            advance_kernel(n, h, S, K, M, wind, self._ext_samples(step0, n), ring, ring_pos, out)
            step = self._step = step0 + n
            t = self.t = step * h
            for tc in mocap.capture_times(t):
                # the true pose at the nearest physics step: state after kernel step s − 1 (s = 0: the
                # last state of the previous chunk, still in the ring)
                s = max(int(round(tc * rate)) - step0, 0)
                row = ring[(ring_pos + s - 1) % nring].tolist()  # plain floats for capture()
                mocap.capture(tc, row[0:3], row[6:10], row[3:6], (step0 + s) * h)
            self._ring_pos = (ring_pos + n) % nring
            self._history_steps += n
            steps_done += n
            n_total -= n
        self._steps_in_last_advance = steps_done
        self._release_mocap()

    def _release_mocap(self) -> None:
        """Hand the samples that became available to the caller's queue and to the estimate's EKF2
        model (fused on its delayed horizon). The model runs lazily, up to now when the estimate is
        read (or when 32 samples are waiting), so a caller that never reads it does not pay for it."""
        released = self._mocap.release(self.t)
        if released:
            self._mocap_ready.extend(released)
            ekf = self._ekf
            ekf.fuse_rows(self._mocap.released_aux)
            if ekf.waiting >= 32:
                ekf.advance_to(self.t)

    WIND_BLOCK_S = 1.0  # wind is sampled (vectorized) this far ahead, re-sampled if the field changes

    def _wind_samples(self, step0: int, n: int) -> np.ndarray:
        """Wind (n, 3) NED m/s at the starts of physics steps step0 … step0 + n − 1 (block-cached)."""
        version = self.wind.version
        start = self._wind_start
        if (start < 0 or version != self._wind_version or step0 < start
                or step0 + n > start + self._wind_len):
            m = max(n, int(round(self.WIND_BLOCK_S * self.rate_hz)))
            times = (step0 + np.arange(m)) * self.h
            w = np.ascontiguousarray(self.wind.sample(times), dtype=np.float64)
            if not np.all(np.isfinite(w)):  # a broken field must not poison the state
                w = np.nan_to_num(w, nan=0.0, posinf=0.0, neginf=0.0)
            self._wind_cache = w
            self._wind_len = w.shape[0]
            self._wind_start, self._wind_version = step0, version
            start = step0
        return self._wind_cache[step0 - start:step0 - start + n]

    def _zero_wind(self, n: int) -> np.ndarray:
        z = getattr(self, "_zeros", None)
        if z is None or z.shape[0] < n:
            z = self._zeros = np.zeros((max(n, self._chunk), 3))
        return z[:n]

    def _capture_mocap_now(self) -> None:
        x = self.x.tolist()
        for tc in self._mocap.capture_times(self.t):
            self._mocap.capture(tc, x[0:3], x[6:10], x[3:6], self.t)
        self._release_mocap()

    # ---------------------------------------------------------------- outputs
    @property
    def state(self) -> TrueState:
        """The true state now (copies)."""
        x = self.x.copy()   # one private copy; the fields are views of it
        o = self._out.copy()
        b = self.bat.tolist()     # plain floats: cheaper than numpy scalars (read every tick)
        f = self.flags.tolist()
        return TrueState(
            t=self.t, position_ned=x[0:3], velocity_ned=x[3:6], q_wxyz=x[6:10],
            omega_frd=x[10:13], accel_ned=o[O_ACC:O_ACC + 3],
            landed=f[F_LANDED] != 0.0, rotor_thrust_N=o[O_T:O_T + 4],
            battery_voltage_V=b[B_V], battery_current_A=b[B_I],
            armed=f[F_ARMED] != 0.0, battery_remaining=self._state_of_charge(b[B_CHARGE]),
            motor_command=self.u.copy())

    def record_sample(self) -> RecordSample:
        """What a per-tick recorder reads, in one call: copies of the true state's and the last
        physics step's disturbance values (the same values as :attr:`state` / :attr:`truth`,
        without building those records or the means)."""
        x = self.x.copy()
        o = self._out.copy()
        return RecordSample(x[0:3], x[3:6], x[6:10], o[O_T:O_T + 4], bool(self.flags[F_LANDED] != 0.0),
                            o[O_F:O_F + 3], o[O_TAU:O_TAU + 3], o[O_W:O_W + 3])

    @property
    def truth(self) -> Truth:
        """Disturbance ground truth: last physics step and mean over the last advance()."""
        o = self._out.copy()
        mean = o[O_FSUM:O_WSUM + 3] / max(self._steps_in_last_advance, 1)
        return Truth(wind_ned=o[O_W:O_W + 3], force_dist_ned_N=o[O_F:O_F + 3],
                     torque_dist_frd_Nm=o[O_TAU:O_TAU + 3], wind_mean_ned=mean[6:9],
                     force_dist_mean_ned_N=mean[0:3], torque_dist_mean_frd_Nm=mean[3:6])

    @property
    def eso_torque_estimate_frd_Nm(self) -> np.ndarray | None:
        """The attitude ESO's torque-disturbance estimate τ̂_d (body FRD, N·m); None when it is off."""
        if not self._eso_on:
            return None
        return np.array(eso_torque_estimate(self.eso, self._J))

    def mocap_samples(self) -> list[MocapSample]:
        """Mocap samples that became available since the last call (oldest first)."""
        out = list(self._mocap_ready)
        self._mocap_ready.clear()
        return out

    def next_mocap_available(self) -> float:
        """Simulated time (s) the next mocap sample becomes available (for event-driven callers)."""
        return self._mocap.next_available()

    def estimate(self) -> Estimate:
        """Onboard EKF2-like estimate at the current time (see :class:`plant_sim.state.Estimate`)."""
        t, pos, vel, q, omega, pos_t = self.estimate_values()
        return Estimate(t=t, position_ned=np.array(pos), velocity_ned=np.array(vel), q_wxyz=np.array(q),
                        omega_frd=np.array(omega), position_time=pos_t)

    def estimate_values(self) -> tuple[float, tuple, tuple, tuple, tuple, float]:
        """:meth:`estimate` as plain floats: ``(t, position_ned, velocity_ned, q_wxyz, omega_frd,
        position_time)`` with tuples for the vectors (same units/frames; the runtime's per-tick path).

        Position and velocity are the truth now plus the EKF2 model's error now
        (:class:`plant_sim.ekf.Ekf2ErrorModel`, advanced with the vehicle); ``position_time`` = t.
        """
        x = self.x.tolist()
        ekf = self._ekf
        ekf.advance_to(self.t)
        ex, ey, ez, evx, evy, evz = ekf.error()
        return (self.t, (x[0] + ex, x[1] + ey, x[2] + ez), (x[3] + evx, x[4] + evy, x[5] + evz),
                (x[6], x[7], x[8], x[9]), (x[10], x[11], x[12]), self.t)

    @property
    def estimate_error(self) -> tuple[float, float, float, float, float, float]:
        """The onboard estimate's error now: position (m) and velocity (m/s), NED, estimate − truth."""
        self._ekf.advance_to(self.t)
        return self._ekf.error()

    @property
    def mocap_clock(self) -> tuple[float, float]:
        """The mocap clock: (phase of the first frame after t = 0 in s, relative rate error)."""
        return self._mocap.phase, self._mocap.rate_error

    # ---------------------------------------------------------------- battery / equilibrium
    def _emf(self) -> float:
        p = self.params
        return float(open_circuit_voltage(self.bat[B_CHARGE], self._P[P_CAP_AS], float(p.battery_cells),
                                          p.cell_full_V, p.cell_empty_V))

    @property
    def battery_voltage_V(self) -> float:
        return float(self.bat[B_V])

    @property
    def battery_current_A(self) -> float:
        return float(self.bat[B_I])

    @property
    def battery_remaining(self) -> float:
        """State of charge, 0..1."""
        return self._state_of_charge(float(self.bat[B_CHARGE]))

    def _state_of_charge(self, charge_As: float) -> float:
        """State of charge 0..1 after drawing ``charge_As`` (A·s) from the full pack."""
        return min(max(1.0 - charge_As / self._P_list[P_CAP_AS], 0.0), 1.0)

    def _equilibrium(self) -> tuple[float, float, float, float]:
        """(thrust_norm, motor command, voltage V, current A) for level hover in still air now.

        Same formulas as the kernel (battery.py, rotors.py), in plain floats because callers ask
        every control tick.
        """
        P = self._P_list
        T_each = P[P_MASS] * P[P_G] / 4.0
        p_el = 4.0 * T_each * math.sqrt(T_each) * P[P_IND] / P[P_EFF] + P[P_AVI]   # battery.py
        soc = self._state_of_charge(float(self.bat[B_CHARGE]))
        emf = P[P_CELLS] * (P[P_CELL_EMPTY] + (P[P_CELL_FULL] - P[P_CELL_EMPTY]) * soc)
        disc = emf * emf - 4.0 * P[P_RPACK] * p_el
        v = 0.5 * (emf + math.sqrt(disc)) if disc >= 0.0 else 0.5 * emf
        y = T_each / (P[P_TMAX] * (v / P[P_VREF]) ** 2)          # normalized thrust on the true curve
        f = P[P_FAC]
        if f < 1e-9:
            u = y
        else:
            b = 1.0 - f
            u = (-b + math.sqrt(b * b + 4.0 * f * y)) / (2.0 * f)   # motor command (true curve)
        u = min(u, 1.0)
        f_ap = P[P_FAC_AP]
        t_norm = f_ap * u * u + (1.0 - f_ap) * u   # what the autopilot's THR_MDL_FAC maps to u
        return t_norm, u, v, p_el / v

    def hover_thrust_norm(self) -> float:
        """Normalized collective thrust that holds a level hover in still air at the current battery state."""
        return self._equilibrium()[0]


__all__ = ["SimVehicle"]
