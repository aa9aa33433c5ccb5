"""The onboard estimate's error: an error-state replica of PX4 EKF2's position/velocity path.

PX4's EKF2 (src/modules/ekf2/EKF/) does not publish the latest mocap sample. It runs its filter on a
*delayed fusion horizon* t_h = now − EKF2_DELAY_MAX (estimator_interface.cpp: the IMU buffer is
EKF2_DELAY_MAX / EKF2_PREDICT_US long), fuses each external-vision (mocap) sample there at its
capture time (``pop_first_older_than(imu_delayed.time_us)``: at the first filter step at/after the
sample's time), and an *output predictor* (output_predictor/output_predictor.cpp) integrates the
IMU from the horizon to now and is pulled towards the delayed EKF states by a complementary filter
(``correctOutputStates``: velocity/position gains dt/EKF2_TAU_VEL, dt/EKF2_TAU_POS plus a 0.1·gain²
integral term, the correction added to the whole output buffer). What vehicle_local_position (→
LOCAL_POSITION_NED) carries is that output: position and velocity **at the current time**.

For position and velocity this machinery is linear, so its *error* can be simulated exactly without
simulating the states: estimate(now) = truth(now) + e(now). Per NED axis (the axes are decoupled for
3-D position fusion with the same noise on every axis):

- IMU: the accelerometer's error after the EKF's bias correction is b − b̂ + w, w white with density
  ``imu_accel_noise_mps2_rthz`` (on each filter step δv gets N(0, N²·dt)), the true bias b a
  first-order Gauss-Markov process: driven by ``imu_accel_bias_walk_mps3_rthz`` (random-walk density)
  with correlation time ``imu_accel_bias_tau_s`` (0: a pure random walk). The tilt error's g·δθ acts on the horizontal
  axes like a slowly varying accelerometer bias and is lumped into b.
- EKF at the horizon: error (p, v) integrates that IMU error (trapezoidal position, as PX4), its
  bias estimate b̂ is a state; each fusion is a Kalman update with the filter's *own* covariance P
  (3×3, propagated with PX4's process noise: δv variance (EKF2_ACC_NOISE·dt)², bias variance growth
  (EKF2_ACC_B_NOISE·dt)², covariance.cpp) and R = max(σ_mocap², EKF2_EVP_NOISE²) (EKF2_EV_NOISE_MD = 0:
  the parameter lower-bounds the reported variance). The innovation's error is the mocap noise plus
  the truth's motion between the sample's pose time and the filter step it is fused at.
- Output predictor at now: integrates the same IMU error (with the EKF's current b̂), and each filter
  step applies PX4's complementary-filter correction computed from its own buffered error at the
  horizon against the EKF's error there.

Everything runs on the filter's own grid (EKF2_PREDICT_US, 10 ms); the error is held between grid
points (it changes by micrometres in 10 ms), the truth is not: no lag is added. Deterministic per
seed (the noise comes from the caller's Generator, drawn in blocks of the same stream).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# state vector layout, per axis a at offset 8·a
S_EP, S_EV, S_BHAT, S_BTRUE, S_OP, S_OV, S_IP, S_IV = range(8)
S_STRIDE = 8
# ring (output buffer) columns per axis at offset 4·a: δv noise, true bias, output p error, output v error
R_W, R_B, R_OP, R_OV = range(4)
R_STRIDE = 4
# packed parameters
K_DT, K_QV, K_QB, K_R, K_GV, K_GP, K_SW, K_SB, K_BDECAY = range(9)
# fusion queue columns: pose time (s), noise x y z (m), true velocity x y z (m/s)
F_T, F_N, F_V = 0, 1, 4
F_COLS = 7


@njit(cache=True)
def _predict_cov(P, dt, qv, qb):
    """P ← F P Fᵀ + Q for the per-axis error (p, v, b̂) with δv = −δb̂·dt + w (trapezoidal p)."""
    # F = [[1, dt, -dt²/2], [0, 1, -dt], [0, 0, 1]]
    f02 = -0.5 * dt * dt
    f12 = -dt
    a = np.empty((3, 3))
    for j in range(3):   # a = F P
        a[0, j] = P[0, j] + dt * P[1, j] + f02 * P[2, j]
        a[1, j] = P[1, j] + f12 * P[2, j]
        a[2, j] = P[2, j]
    for i in range(3):   # P = a Fᵀ
        P[i, 0] = a[i, 0] + dt * a[i, 1] + f02 * a[i, 2]
        P[i, 1] = a[i, 1] + f12 * a[i, 2]
        P[i, 2] = a[i, 2]
    # δv noise enters v fully and p by dt/2 (trapezoid); bias random walk
    P[0, 0] += qv * 0.25 * dt * dt
    P[0, 1] += qv * 0.5 * dt
    P[1, 0] += qv * 0.5 * dt
    P[1, 1] += qv
    P[2, 2] += qb


X_S, X_P, X_PRM = 0, 24, 33
X_SIZE = 42


@njit(cache=True)
def ekf_error_steps(k0, n, X, ring, noise, noise_i, fus, nfus):
    """Advance the error model by n filter steps: grid steps k0+1 … k0+n (time k·dt is "now").

    X: state (24,) at X_S, EKF covariance (3×3, row-major) at X_P, packed parameters at X_PRM;
    ring: (nh+1, 12) output buffer, row k % (nh+1), nh = the horizon length in steps; noise: (m, 6)
    standard normals, rows used from noise_i; fus: (q, 7) fusion queue (pose time, noise xyz, true
    velocity xyz), the first nfus rows valid, time-ordered. Returns (noise rows used, fusions
    consumed, then the output error now: position x y z, velocity x y z).
    """
    S = X[X_S:X_S + 24]
    P = X[X_P:X_P + 9].reshape((3, 3))
    prm = X[X_PRM:X_PRM + 9]
    nb = ring.shape[0]
    nh = nb - 1
    dt = prm[K_DT]
    qv, qb, R = prm[K_QV], prm[K_QB], prm[K_R]
    gv, gp = prm[K_GV], prm[K_GP]
    sw, sb, bdecay = prm[K_SW], prm[K_SB], prm[K_BDECAY]
    used = 0
    fi = 0
    for j in range(n):
        k = k0 + 1 + j
        row = k % nb
        g = noise[noise_i + used]
        used += 1
        # --- IMU error now; output predictor integrates it (calculateOutputStates)
        for a in range(3):
            o = a * S_STRIDE
            w = sw * g[a]
            S[o + S_BTRUE] = bdecay * S[o + S_BTRUE] + sb * g[3 + a]   # Gauss-Markov bias
            ov = S[o + S_OV]
            ov_new = ov + (S[o + S_BTRUE] - S[o + S_BHAT]) * dt + w
            S[o + S_OP] += 0.5 * (ov + ov_new) * dt
            S[o + S_OV] = ov_new
            r = a * R_STRIDE
            ring[row, r + R_W] = w
            ring[row, r + R_B] = S[o + S_BTRUE]
            ring[row, r + R_OP] = S[o + S_OP]
            ring[row, r + R_OV] = S[o + S_OV]
        # --- EKF at the delayed horizon t_h = (k − nh)·dt: predict with the IMU error of that step
        kh = k - nh
        hrow = kh % nb
        t_h = kh * dt
        for a in range(3):
            o = a * S_STRIDE
            r = a * R_STRIDE
            ev = S[o + S_EV]
            ev_new = ev + (ring[hrow, r + R_B] - S[o + S_BHAT]) * dt + ring[hrow, r + R_W]
            S[o + S_EP] += 0.5 * (ev + ev_new) * dt
            S[o + S_EV] = ev_new
        _predict_cov(P, dt, qv, qb)
        # --- fuse the mocap samples whose pose time the horizon has reached
        while fi < nfus and fus[fi, F_T] <= t_h + 1e-9:
            s = P[0, 0] + R
            k_p, k_v, k_b = P[0, 0] / s, P[1, 0] / s, P[2, 0] / s
            lag = t_h - fus[fi, F_T]
            for a in range(3):
                o = a * S_STRIDE
                innov = fus[fi, F_N + a] - fus[fi, F_V + a] * lag - S[o + S_EP]
                S[o + S_EP] += k_p * innov
                S[o + S_EV] += k_v * innov
                S[o + S_BHAT] += k_b * innov
            p0 = P[0, 0]
            p1 = P[0, 1]
            p2 = P[0, 2]
            kk = (k_p, k_v, k_b)
            for i in range(3):
                P[i, 0] -= kk[i] * p0
                P[i, 1] -= kk[i] * p1
                P[i, 2] -= kk[i] * p2
            fi += 1
        # --- output predictor: track the EKF at the horizon (correctOutputStates)
        for a in range(3):
            o = a * S_STRIDE
            r = a * R_STRIDE
            vel_err = S[o + S_EV] - ring[hrow, r + R_OV]
            pos_err = S[o + S_EP] - ring[hrow, r + R_OP]
            S[o + S_IV] += vel_err
            S[o + S_IP] += pos_err
            cv = vel_err * gv + S[o + S_IV] * gv * gv * 0.1
            cp = pos_err * gp + S[o + S_IP] * gp * gp * 0.1
            for i in range(nb):   # applyCorrectionToOutputBuffer: constant offsets on the whole buffer
                ring[i, r + R_OV] += cv
                ring[i, r + R_OP] += cp
            S[o + S_OV] += cv
            S[o + S_OP] += cp
    return (used, fi, S[S_OP], S[S_STRIDE + S_OP], S[2 * S_STRIDE + S_OP],
            S[S_OV], S[S_STRIDE + S_OV], S[2 * S_STRIDE + S_OV])


class Ekf2ErrorModel:
    """Error of the onboard EKF2-like estimate (position m, velocity m/s, NED) at the current time.

    ``params``: :class:`plant_sim.params.MocapParams` (its ``ekf_*`` and ``imu_*`` fields and the
    mocap noise); ``rng``: the estimate's own noise stream. ``fuse(pose_t, noise, velocity)`` queues a
    mocap sample that has become available (its pose time, its position noise, the true velocity at
    that time); ``advance_to(t)`` runs the filter grid up to t; ``error()`` → (ex, ey, ez, evx, evy,
    evz) as plain floats. See the module docstring for the model and its PX4 sources.
    """

    BURN_IN_S = 30.0   # start near the steady state (≫ the filter's time constants, ~3 s; the bias's own
                       # Gauss-Markov variance is reached only slowly, it starts at 0 = freshly calibrated)
    NOISE_BLOCK = 2048

    def __init__(self, params, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.dt = float(params.ekf_predict_s)
        self._inv_dt = 1.0 / self.dt
        self.nh = max(1, int(math.ceil(params.ekf_delay_max_s / self.dt - 1e-9)))
        prm = np.zeros(9)
        prm[K_DT] = self.dt
        prm[K_QV] = (params.ekf_acc_noise_mps2 * self.dt) ** 2
        prm[K_QB] = (params.ekf_acc_bias_noise_mps3 * self.dt) ** 2
        prm[K_R] = max(params.position_noise_m ** 2, params.ekf_evp_noise_m ** 2)
        prm[K_GV] = self.dt / min(max(params.ekf_tau_vel_s, self.dt), 10.0)
        prm[K_GP] = self.dt / min(max(params.ekf_tau_pos_s, self.dt), 10.0)
        prm[K_SW] = params.imu_accel_noise_mps2_rthz * math.sqrt(self.dt)
        tau_b = params.imu_accel_bias_tau_s
        prm[K_BDECAY] = math.exp(-self.dt / tau_b) if tau_b > 0.0 else 1.0
        prm[K_SB] = params.imu_accel_bias_walk_mps3_rthz * math.sqrt(self.dt)
        self._prm = prm
        self._fus = np.zeros((64, F_COLS))
        self.reset()

    @property
    def S(self) -> np.ndarray:
        """The error state (24,): per axis E_p, E_v, b̂, b, output p, output v, integrals."""
        return self.X[X_S:X_S + 24]

    @property
    def P(self) -> np.ndarray:
        """The EKF's own covariance (3×3) of its per-axis (p, v, b̂) error."""
        return self.X[X_P:X_P + 9].reshape(3, 3)

    def reset(self) -> None:
        self.X = np.zeros(X_SIZE)
        self.X[X_P:X_P + 9] = np.diag([1e-2, 1e-2, 1e-3]).ravel()
        self.X[X_PRM:X_PRM + 9] = self._prm
        self.ring = np.zeros((self.nh + 1, 3 * R_STRIDE))
        self._noise = np.zeros((0, 6))
        self._noise_i = 0
        self._nfus = 0
        self._queued: list[tuple] = []   # fusions not yet copied into the kernel's queue
        self._err = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        # burn-in on negative time with fusions at the mocap rate (pose noise drawn here, vehicle still);
        # each 0.5 s chunk queues ≤ 26 samples, within the kernel's 64-row queue
        period = 1.0 / self.params.rate_hz
        self._k = -int(round(self.BURN_IN_S / self.dt))
        t0 = self._k * self.dt
        n_samples = int(math.ceil(-t0 / period - 1e-9))
        noise = (self.rng.standard_normal((n_samples, 3)) * self.params.position_noise_m).tolist()
        i = 0
        while self._k < 0:
            n = min(50, -self._k)
            t_h_end = (self._k + n - self.nh) * self.dt
            while i < n_samples and t0 + i * period <= t_h_end + 1e-9:
                self.fuse(t0 + i * period, noise[i], (0.0, 0.0, 0.0))
                i += 1
            self._run(n)
        while i < n_samples:   # burn-in samples the horizon has not reached yet stay queued
            self.fuse(t0 + i * period, noise[i], (0.0, 0.0, 0.0))
            i += 1

    def _run(self, n: int) -> None:
        if n <= 0:
            return
        queued = self._queued
        if queued:
            room = self._fus.shape[0] - self._nfus
            if len(queued) > room:   # a long stall: PX4's observation buffer drops the oldest
                keep = self._fus[:self._nfus].tolist() + queued
                keep = keep[-self._fus.shape[0]:]
                self._fus[:len(keep)] = keep
                self._nfus = len(keep)
            else:
                self._fus[self._nfus:self._nfus + len(queued)] = queued
                self._nfus += len(queued)
            queued.clear()
        if self._noise_i + n > self._noise.shape[0]:
            # keep the rows not used yet: the stream is consumed row by row whatever the chunk sizes,
            # so the estimate does not depend on when (or how often) it is read
            self._noise = np.concatenate((self._noise[self._noise_i:],
                                          self.rng.standard_normal((max(self.NOISE_BLOCK, n), 6))))
            self._noise_i = 0
        used, fused, ex, ey, ez, evx, evy, evz = ekf_error_steps(self._k, n, self.X, self.ring, self._noise,
                                                                 self._noise_i, self._fus, self._nfus)
        self._err = (ex, ey, ez, evx, evy, evz)
        self._noise_i += used
        self._k += n
        if fused:
            rest = self._nfus - fused
            if rest > 0:
                self._fus[:rest] = self._fus[fused:self._nfus]
            self._nfus = rest

    def fuse_rows(self, rows: list[tuple]) -> None:
        """Queue several samples at once, each ``(pose_t, nx, ny, nz, vx, vy, vz)`` (see :meth:`fuse`)."""
        self._queued.extend(rows)

    def fuse(self, pose_t: float, noise, velocity) -> None:
        """Queue a mocap sample available now: pose time (s), its position noise (m, NED), true
        velocity at that time (m/s, NED). Fused when the delayed horizon reaches ``pose_t``."""
        self._queued.append((pose_t, noise[0], noise[1], noise[2], velocity[0], velocity[1], velocity[2]))

    @property
    def waiting(self) -> int:
        """Fusions queued since the model last ran."""
        return len(self._queued)

    def advance_to(self, t: float) -> None:
        """Run the filter steps up to time t (s): grid steps k with k·dt ≤ t."""
        n = int(t * self._inv_dt + 1e-9) - self._k   # floor for t ≥ 0 (the grid starts at 0)
        if n > 0:
            self._run(n)

    def error(self) -> tuple[float, float, float, float, float, float]:
        """(position error x, y, z in m, velocity error x, y, z in m/s) of the estimate now."""
        return self._err

    @property
    def kalman_gain(self) -> tuple[float, float, float]:
        """The gain a fusion would use now: (position, velocity 1/s, bias 1/s²) per m of innovation."""
        s = self.P[0, 0] + self._prm[K_R]
        return float(self.P[0, 0] / s), float(self.P[1, 0] / s), float(self.P[2, 0] / s)


__all__ = ["Ekf2ErrorModel", "ekf_error_steps"]
