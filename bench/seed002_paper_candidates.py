"""Seed 002 case 1 in paper mode: which reading of the paper gives its Table 1 RMS?

Runs ``tsmc_gndob`` on the ideal wrench plant (gcs.trials.ideal_plant, configs/trials/spiral_seed002_paper.toml)
under candidate readings of what the paper leaves open or might mean, and prints RMS x y z against Table 1
(0.1418 0.1471 0.0346 m). Last, the RMS that a uniform time lag τ of the vehicle behind ξ_d (eq. 70) gives
by itself: on the circle the along-track error v τ splits into x and y (RMS ≈ 3 τ / √2 m), and z gets the
climb rate times τ (0.5 τ m).

    python bench/seed002_paper_candidates.py
"""

from __future__ import annotations

import contextlib
import copy
import math
import sys
from collections import deque
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402

from gcs.trials import ideal_plant  # noqa: E402

PAPER = np.array([0.1418, 0.1471, 0.0346])   # seed 002 Table 1, proposed method (m)
TRIAL = Path(__file__).resolve().parent.parent / "configs" / "trials" / "spiral_seed002_paper.toml"


def line(label: str, rms) -> None:
    r = np.asarray(rms, float)
    d = 100.0 * (r / PAPER - 1.0)
    print(f"{label:62s} {r[0]:7.4f} {r[1]:7.4f} {r[2]:7.4f}   {d[0]:+6.0f} % {d[1]:+6.0f} % {d[2]:+6.0f} %")


def fly(label: str, trial) -> ideal_plant.IdealRun:
    run = ideal_plant.run_ideal(trial, "tsmc_gndob")
    line(label + (" (crashed)" if run.metrics["crashed"] else ""), run.metrics["rms_m"])
    return run


@contextlib.contextmanager
def state_delay(steps: int):
    """The station and attitude law see the plant's state ``steps`` samples late."""
    cls = ideal_plant.IdealWrenchPlant
    orig = cls.measure
    buf: deque = deque()

    def late(self, t):
        buf.append(orig(self, t))
        while len(buf) > steps + 1:
            buf.popleft()
        return buf[0]
    cls.measure = late
    try:
        yield
    finally:
        cls.measure = orig


def main() -> int:
    base = ideal_plant.load_ideal_trial(TRIAL)
    print(f"{'candidate':62s} {'RMS x':>7s} {'RMS y':>7s} {'RMS z':>7s}   vs Table 1 (x, y, z)")
    line("Table 1 (paper)", PAPER)
    run = fly("as configured: on xi_d(0) with its velocity", base)
    err = run.pos - run.ref
    for a, b in ((0.0, 5.0), (5.0, 40.0)):
        s = (run.t >= a) & (run.t <= b)
        line(f"  same run, window {a:.0f}-{b:.0f} s", np.sqrt(np.mean(err[s] ** 2, axis=0)))

    t = copy.deepcopy(base)
    t.initial["velocity_ned"] = [0.0, 0.0, 0.0]
    fly("initial state: at xi_d(0), at rest", t)
    t = copy.deepcopy(base)
    t.initial.update(position_ned=[0.0, 0.0, 0.0], velocity_ned=[0.0, 0.0, 0.0])
    fly("initial state: at the origin, at rest", t)
    t = copy.deepcopy(base)
    t.reference["omega_rad_s"] = 2.0 * math.pi / 10.0
    fly("eq. 70 read as sin(2 pi t / 10)", t)
    t = copy.deepcopy(base)
    t.disturbance["units"] = "acceleration"
    fly("eq. 71 read as accelerations (m/s^2, rad/s^2)", t)
    t = copy.deepcopy(base)
    t.disturbance.update(force_ned=[0.0] * 3, force_sines=[], torque_frd=[0.0] * 3, torque_sines=[])
    fly("no disturbance", t)
    for rate in (5.0, 10.0, 40.0):           # the unprinted beta3: linearized reaching rate of the attitude TSMC
        t = copy.deepcopy(base)
        t.attitude["tsmc_gndob"]["beta3"] = rate * 2.0 * 30.0 ** 2 / math.pi
        fly(f"attitude reaching rate {rate:.0f} 1/s (beta3 {t.attitude['tsmc_gndob']['beta3']:.0f})", t)
    t = copy.deepcopy(base)
    t.attitude["tsmc_gndob"] = {"law": "pd"}
    fly("PD attitude loop instead of the TSMC", t)
    t = copy.deepcopy(base)
    t.dt = 0.01
    fly("step 0.01 s", t)
    for k in (3, 4):
        with state_delay(k):
            fly(f"state seen {k} steps ({0.02 * k:.2f} s) late", base)

    ts = np.arange(0.0, base.duration + 1e-9, base.dt)
    ref = np.array([base.ref_at(x)[0] for x in ts])
    for tau in (0.0668, 0.0692):
        lag = np.array([base.ref_at(x - tau)[0] for x in ts])
        line(f"a uniform lag of {tau:.4f} s behind xi_d, nothing else", np.sqrt(np.mean((lag - ref) ** 2, axis=0)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
