"""What the vehicle kernel reads per physics step besides its state: wind and scripted disturbances.

Both are sampled in Python before a kernel call, vectorized over the chunk's step times
(step k starts at simulated time k · h, s):

- :class:`WindBlocks`: the wind field's velocity (m/s, NED), sampled ``BLOCK_S`` ahead and cached,
  re-sampled when the field changes (its ``version``) or the chunk leaves the block.
- :class:`ExternalDisturbance`: an extra force (N, world NED) and torque (N·m, body FRD), each a
  constant 3-vector or a field with ``sample(t) -> (n, 3)``.
"""

from __future__ import annotations

import math

import numpy as np

from plant_sim.wind import WindField


def finite_vector(values, n: int) -> list[float] | None:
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


class WindBlocks:
    """Block-cached wind samples (m/s, NED) of ``field`` at the starts of physics steps of ``h`` s
    (``rate_hz`` = 1/h); ``field`` None is still air (zeros, ``chunk`` rows: the longest kernel call)."""

    BLOCK_S = 1.0  # wind is sampled (vectorized) this far ahead, re-sampled if the field changes

    def __init__(self, field: WindField | None, h: float, rate_hz: float, chunk: int) -> None:
        self.field = field
        self._h = h
        self._rate_hz = rate_hz
        self._zeros = np.zeros((chunk, 3))
        self._cache = self._zeros
        self._version = -1
        self.reset()

    def reset(self) -> None:
        """Forget the cached block and restart the field (its own ``reset()``)."""
        if self.field is not None:
            self.field.reset()
        self._start = -1
        self._len = 0

    def samples(self, step0: int, n: int) -> np.ndarray:
        """Wind (n, 3) NED m/s at the starts of physics steps step0 … step0 + n − 1 (n ≤ chunk)."""
        field = self.field
        if field is None:
            return self._zeros[:n]
        version = field.version
        start = self._start
        if (start < 0 or version != self._version or step0 < start
                or step0 + n > start + self._len):
            m = max(n, int(round(self.BLOCK_S * self._rate_hz)))
            times = (step0 + np.arange(m)) * self._h
            w = np.ascontiguousarray(field.sample(times), dtype=np.float64)
            if not np.all(np.isfinite(w)):  # a broken field must not poison the state
                w = np.nan_to_num(w, nan=0.0, posinf=0.0, neginf=0.0)
            self._cache = w
            self._len = w.shape[0]
            self._start, self._version = step0, version
            start = step0
        return self._cache[step0 - start:step0 - start + n]


class ExternalDisturbance:
    """A scripted wrench, force (N, world NED) then torque (N·m, body FRD), sampled per physics step
    of ``h`` s into a (chunk, 6) block; zero until :meth:`set`."""

    def __init__(self, h: float, chunk: int) -> None:
        self._h = h
        self._const = np.zeros(6)          # constant part: force NED (N), torque FRD (N·m)
        self._fields: tuple = (None, None)
        self._block = np.zeros((chunk, 6))
        self._block_valid = True     # _block rows all equal _const (no field parts)

    def set(self, force_ned_N=(0.0, 0.0, 0.0), torque_frd_Nm=(0.0, 0.0, 0.0)) -> bool:
        """Each argument a constant 3-vector or a field with ``sample(t) -> (n, 3)`` (simulated t, s).
        Invalid input is ignored (returns False)."""
        parts = []
        for value in (force_ned_N, torque_frd_Nm):
            if hasattr(value, "sample"):
                parts.append((value, [0.0, 0.0, 0.0]))
                continue
            vec = finite_vector(value, 3)
            if vec is None:
                return False
            parts.append((None, vec))
        (ff, fv), (tf, tv) = parts
        self._const[0:3] = fv
        self._const[3:6] = tv
        self._fields = (ff, tf)
        self._block_valid = False
        return True

    def samples(self, step0: int, n: int) -> np.ndarray:
        """(n, 6) extra force/torque at the starts of physics steps step0 … step0 + n − 1."""
        block = self._block[:n]
        ff, tf = self._fields
        if ff is None and tf is None:
            if not self._block_valid:  # constant disturbance: the block is refilled only when it changes
                self._block[:] = self._const
                self._block_valid = True
            return block
        block[:] = self._const
        self._block_valid = False
        times = (step0 + np.arange(n)) * self._h
        for field, cols in ((ff, slice(0, 3)), (tf, slice(3, 6))):
            if field is not None:
                vals = np.asarray(field.sample(times), dtype=float).reshape(n, 3)
                block[:, cols] = np.nan_to_num(vals, nan=0.0, posinf=0.0, neginf=0.0)
        return block
