"""The vehicle's numba kernel: N physics steps of the whole model in one call.

PX4-like attitude P → rate PID → quad-X mixer → ESC lag → thrust (P_V with battery voltage) →
rotor wrench + aerodynamic wrench (air-relative drag, rotor H-force, centre of pressure) → rigid
body on SE(3) with ground contact, plus the optional attitude torque observer and the battery.
The arguments are packed as laid out in :mod:`plant_sim.vehicle_layout`. Frames and units:
world NED, body FRD, q = (w, x, y, z) body → world, SI units. Wrapped by
:class:`plant_sim.vehicle.SimVehicle`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
from numba import njit

from plant_sim.aero import aero_wrench
from plant_sim.autopilot.attitude_control import attitude_rate_setpoint
from plant_sim.autopilot.attitude_eso import OBSERVER_STATE, eso_torque_estimate, observer_update
from plant_sim.autopilot.mixer import mix_quad_x
from plant_sim.autopilot.rate_control import limit_rate_setpoint, rate_pid
from plant_sim.battery import electrical_power, open_circuit_voltage, terminal_voltage
from plant_sim.dynamics import ground_contact, quat_to_rot, rotation_step, translation_step
from plant_sim.rotors import command_from_normalized_thrust, esc_step, rotor_wrench, thrust_from_command, voltage_scale
from plant_sim.vehicle_layout import (B_CHARGE, B_I, B_V, C_ACC, C_INT, C_SATN, C_SATP, C_SIZE, C_UMODEL, C_WPREV,
                                      C_YAWF, F_ARMED, F_ESO, F_LANDED, G_ATT_P, G_INT_LIM, G_KD, G_KFF, G_KI, G_KP,
                                      G_RATE_MAX, K_COP, K_DLIN, K_DQUAD, K_P, K_SPIN, M_G, M_J, M_JINV, M_POS,
                                      MODE_ATTITUDE, MODE_TORQUE, O_ACC, O_ESO_TAU, O_F, O_FSUM, O_T, O_TAU,
                                      O_TAUSUM, O_W, O_WSUM, P_A_DGYRO, P_A_DOWN, P_A_UP, P_A_YAWTQ, P_AVI, P_CAP_AS,
                                      P_CELL_EMPTY, P_CELL_FULL, P_CELLS, P_DRAIN, P_EFF, P_ESO_L1, P_ESO_L2,
                                      P_ESO_LIM, P_FAC, P_FAC_AP, P_G, P_IND, P_KFLAP, P_KH, P_KQ, P_MASS, P_RPACK,
                                      P_SCALE_P, P_SCALE_R, P_SCALE_Y, P_SIZE, P_TMAX, P_TMIN_N, P_VREF, P_YAW_W,
                                      S_BAT, S_CTRL, S_ESO, S_FLG, S_TGT, S_U, S_X, T_MODE, T_Q, T_RATES, T_SIZE,
                                      T_THR, T_YAWFF)

# ---------------------------------------------------------------------------------------------
# numba's on-disk cache keys a function on its own file only; the kernel inlines functions from
# the other plant_sim modules, so drop the whole plant_sim cache when any of their sources change.
_KERNEL_SOURCES = ("vehicle_kernel.py", "vehicle_layout.py", "dynamics.py", "rotors.py", "aero.py", "battery.py",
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
