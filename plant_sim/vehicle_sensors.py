"""The vehicle's sensors as the autopilot and the ground station see them: mocap and the onboard estimate.

:class:`OnboardSensors` makes mocap samples (plant_sim.mocap, 50 Hz on the mocap's own clock)
from the ring buffer of true states the kernel writes, queues the available ones for the caller,
and feeds them to the EKF2 error model (plant_sim.ekf) whose error, added to the truth now, is the
onboard estimate. Frames and units: world NED (m, m/s), q = (w, x, y, z) body FRD → NED, body rates
rad/s FRD, simulated time in s.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from plant_sim.ekf import Ekf2ErrorModel
from plant_sim.mocap import Mocap
from plant_sim.params import MocapParams
from plant_sim.state import MocapSample


class OnboardSensors:
    """Mocap + EKF2-like estimate of one vehicle, seeded from ``seed`` (streams 1: mocap noise,
    2: estimator noise, 3: mocap clock), starting at simulated time 0."""

    def __init__(self, params: MocapParams, seed: int) -> None:
        rng_mocap = np.random.default_rng(np.random.SeedSequence([seed, 1]))
        rng_est = np.random.default_rng(np.random.SeedSequence([seed, 2]))
        self._ekf = Ekf2ErrorModel(params, rng_est)
        self._mocap = Mocap(params, rng_mocap, clock_rng=np.random.default_rng(np.random.SeedSequence([seed, 3])))
        self._mocap.reset(0.0)
        self._ready: deque[tuple] = deque(maxlen=4096)   # raw samples (plant_sim.mocap.Mocap.build)

    def capture_chunk(self, ring: np.ndarray, ring_pos: int, step0: int, t: float, rate_hz: float,
                      h: float) -> None:
        """Capture the mocap frames due up to ``t`` (s) after a kernel call that started at physics step
        ``step0`` and wrote its states to ``ring`` from row ``ring_pos`` (the ring's rows: x of 13)."""
        mocap = self._mocap
        if mocap.next_capture_t > t + 1e-9:
            return   # no frame due (capture_times' own test, without building its empty list)
        nring = ring.shape[0]
        for tc in mocap.capture_times(t):
            # the true pose at the nearest physics step: state after kernel step s − 1 (s = 0: the
            # last state of the previous chunk, still in the ring)
            s = max(int(round(tc * rate_hz)) - step0, 0)
            row = ring[(ring_pos + s - 1) % nring].tolist()  # plain floats for capture()
            mocap.capture(tc, row[0:3], row[6:10], row[3:6], (step0 + s) * h)

    def capture_now(self, t: float, x: list[float]) -> None:
        """Capture the frames due up to ``t`` (s) from the state ``x`` now, then :meth:`release`."""
        for tc in self._mocap.capture_times(t):
            self._mocap.capture(tc, x[0:3], x[6:10], x[3:6], t)
        self.release(t)

    def release(self, t: float) -> None:
        """Hand the samples that became available by ``t`` (s) to the caller's queue and to the
        estimate's EKF2 model (fused on its delayed horizon). The model runs lazily, up to now when the
        estimate is read (or when 32 samples are waiting), so a caller that never reads it does not pay."""
        if self._mocap.next_release_t > t + 1e-9:
            return   # nothing pending is available yet (release_raw's own test)
        released = self._mocap.release_raw(t)
        if released:
            self._ready.extend(released)
            ekf = self._ekf
            ekf.fuse_rows(self._mocap.released_aux)
            if ekf.waiting >= 32:
                ekf.advance_to(t)

    def take_samples(self) -> list[MocapSample]:
        """Mocap samples that became available since the last call (oldest first)."""
        build = Mocap.build
        out = [build(raw) for raw in self._ready]
        self._ready.clear()
        return out

    def drop_samples(self) -> None:
        """Forget the samples that became available (a caller that does not want them: no arrays built)."""
        self._ready.clear()

    def next_available(self) -> float:
        """Simulated time (s) the next mocap sample becomes available."""
        return self._mocap.next_available()

    def error(self, t: float) -> tuple[float, float, float, float, float, float]:
        """The estimate's error at ``t`` (s): position (m) and velocity (m/s), NED, estimate − truth."""
        ekf = self._ekf
        ekf.advance_to(t)
        return ekf.error()

    @property
    def clock(self) -> tuple[float, float]:
        """The mocap clock: (phase of the first frame after t = 0 in s, relative rate error)."""
        return self._mocap.phase, self._mocap.rate_error
