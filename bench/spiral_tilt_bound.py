"""What the 15° inclination limit leaves for seed 002's spiral: a bound for any controller.

A horizontal point mass (seed 002's m = 2 kg) flies the spiral of eq. 70 against the force of eq. 71
(reference and disturbance read from configs/trials/spiral_seed002_paper.toml). Its thrust has the
vertical part the climb needs, m g + d_z (NED, a downward d_z adds thrust), and the horizontal part u with
|u| ≤ tan(limit) (m g + d_z) (an inscribed polygon, so the bound is conservative). A linear program with
full knowledge of the future (reference and disturbance) finds the smallest worst-case per-axis error over
the 40 s: no causal controller can do better, so a fly-away (> 6 m) is the law's, not the vehicle's,
whenever this bound is well below it. Also prints the horizontal acceleration left after cancelling the
disturbance, against the spiral's centripetal need R ω², and the entry: at the spiral's start the reference
steps from hold to 3 m/s along the circle while eq. 71 switches on; the fastest catch-up of that step that
still follows the circle's turn (the disturbance's own push along the path helps) and the lag it costs.

A causal figure beside the bound: a receding-horizon plan (the same LP over the next ``--horizon`` s, the
reference known ahead as any planned trajectory is, the disturbance frozen at its present value, i.e. a
perfect estimate with no preview), replanned every ``--replan`` s, flown on the point mass with the true
disturbance. It is what a controller that respects the limit and plans its catch-up can reach.

    python bench/spiral_tilt_bound.py [--tilt-deg 15] [--dt 0.1] [--horizon 2 4 8] [--replan 0.5]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
from scipy.optimize import linprog  # noqa: E402
from scipy.sparse import lil_matrix  # noqa: E402

from gcs.control.base import GRAVITY  # noqa: E402
from gcs.trials.ideal_plant import load_ideal_trial  # noqa: E402

TRIAL = Path(__file__).resolve().parent.parent / "configs" / "trials" / "spiral_seed002_paper.toml"


def min_worst_error(t, ref, force, m, lim, v0, sides: int = 32) -> float:
    """min over thrust sequences of max_k,axis |p_k − ref_k| (m; zero-order-hold force, exact integration),
    starting on ref[0] with velocity v0 (m/s)."""
    return plan(t, ref, force, m, lim, ref[0], v0, sides)[0]


def plan(t, ref, force, m, lim, p0, v0, sides: int = 32) -> tuple[float, np.ndarray]:
    """The LP of :func:`min_worst_error` from position p0 (m) and velocity v0 (m/s): (worst error m,
    horizontal thrust sequence (n, 2) N)."""
    n = len(t) - 1
    dt = float(t[1] - t[0])
    n_p = 2 * (n + 1)
    i_p = lambda k, a: 2 * k + a              # noqa: E731
    i_v = lambda k, a: n_p + 2 * k + a        # noqa: E731
    i_u = lambda k, a: 2 * n_p + 2 * k + a    # noqa: E731
    i_r = 2 * n_p + 2 * n
    nvar = i_r + 1
    a_eq = lil_matrix((4 * n + 4, nvar))
    b_eq = np.zeros(4 * n + 4)
    row = 0
    for a in range(2):
        a_eq[row, i_p(0, a)] = 1.0
        b_eq[row] = p0[a]
        a_eq[row + 1, i_v(0, a)] = 1.0
        b_eq[row + 1] = v0[a]
        row += 2
    for k in range(n):
        for a in range(2):
            a_eq[row, i_v(k + 1, a)], a_eq[row, i_v(k, a)], a_eq[row, i_u(k, a)] = 1.0, -1.0, -dt / m
            b_eq[row] = dt * force[k, a] / m
            a_eq[row + 1, i_p(k + 1, a)], a_eq[row + 1, i_p(k, a)], a_eq[row + 1, i_v(k, a)] = 1.0, -1.0, -dt
            a_eq[row + 1, i_u(k, a)] = -0.5 * dt * dt / m
            b_eq[row + 1] = 0.5 * dt * dt * force[k, a] / m
            row += 2
    a_ub = lil_matrix((n * sides + 4 * (n + 1), nvar))
    b_ub = np.zeros(n * sides + 4 * (n + 1))
    row = 0
    for k in range(n):
        for j in range(sides):
            th = 2.0 * math.pi * j / sides
            a_ub[row, i_u(k, 0)], a_ub[row, i_u(k, 1)] = math.cos(th), math.sin(th)
            b_ub[row] = lim[k] * math.cos(math.pi / sides)
            row += 1
    for k in range(n + 1):
        for a in range(2):
            a_ub[row, i_p(k, a)], a_ub[row, i_r] = 1.0, -1.0
            b_ub[row] = ref[k, a]
            a_ub[row + 1, i_p(k, a)], a_ub[row + 1, i_r] = -1.0, -1.0
            b_ub[row + 1] = -ref[k, a]
            row += 2
    cost = np.zeros(nvar)
    cost[i_r] = 1.0
    res = linprog(cost, A_ub=a_ub.tocsr(), b_ub=b_ub, A_eq=a_eq.tocsr(), b_eq=b_eq,
                  bounds=[(None, None)] * nvar, method="highs")
    if not res.success:
        raise RuntimeError(res.message)
    u = np.array([[res.x[i_u(k, 0)], res.x[i_u(k, 1)]] for k in range(n)])
    return float(res.x[i_r]), u


def receding_horizon(t, ref, force, m, lim, horizon_s: float, replan_s: float) -> float:
    """Worst per-axis error (m) of the receding-horizon plan (module docstring) flown from rest on ref[0]."""
    dt = float(t[1] - t[0])
    nh, nr = max(int(round(horizon_s / dt)), 1), max(int(round(replan_s / dt)), 1)
    p, v = ref[0].copy(), np.zeros(2)
    worst, k = 0.0, 0
    while k < len(t) - 1:
        end = min(k + nh, len(t) - 1)
        frozen = np.repeat(force[k:k + 1, :2], end - k + 1, axis=0)      # the present disturbance, held
        _, u = plan(t[k:end + 1], ref[k:end + 1], frozen, m, np.full(end - k + 1, lim[k]), p, v)
        for j in range(min(nr, end - k)):
            a = (u[j] + force[k, :2]) / m                                # the true disturbance acts
            p = p + dt * v + 0.5 * dt * dt * a
            v = v + dt * a
            k += 1
            worst = max(worst, float(np.max(np.abs(p - ref[k]))))
    return worst


def entry(ref_v0, ref_a0, f0, m: float, budget_N: float) -> tuple[float, float, float]:
    """The spiral's start: (horizontal thrust left after cancelling the disturbance N, fastest catch-up of
    the reference velocity step s, position lag that catch-up costs m). The catch-up keeps the component of
    the net acceleration across the path equal to the circle's (centripetal) need and puts the rest of the
    budget, plus the disturbance's component along the path, into the along-path acceleration."""
    speed = float(np.hypot(*ref_v0))
    along = np.asarray(ref_v0, float) / speed
    across = np.array([-along[1], along[0]])
    u_across = m * float(ref_a0 @ across) - float(f0 @ across)          # thrust that holds the turn, N
    room = math.sqrt(max(budget_N ** 2 - u_across ** 2, 0.0))
    a_along = (room + float(f0 @ along)) / m                            # m/s²
    t_catch = speed / a_along if a_along > 0.0 else math.inf
    return budget_N - float(np.hypot(*f0)), t_catch, 0.5 * speed * t_catch


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tilt-deg", type=float, default=15.0)
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--horizon", type=float, nargs="+", default=[2.0, 4.0, 8.0], help="receding-horizon plan lengths, s")
    ap.add_argument("--replan", type=float, default=0.5, help="receding-horizon replanning period, s")
    args = ap.parse_args(argv)
    trial = load_ideal_trial(TRIAL)
    m = trial.mass
    t = np.arange(0.0, trial.duration + 1e-9, args.dt)
    ref = np.array([trial.ref_at(x)[0][:2] for x in t])
    v_ref0 = trial.ref_at(0.0)[1][:2]
    f = np.array([trial.disturbance_at(x)[0] for x in t])
    vertical = m * GRAVITY + f[:, 2]
    lim = math.tan(math.radians(args.tilt_deg)) * vertical
    r = trial.reference
    need = r["radius_m"] * r["omega_rad_s"] ** 2
    print(f"tilt limit {args.tilt_deg:g} deg, LP step {args.dt:g} s, full preview")
    print(f"  start at rest on xi_d(0) (the rig):    min worst-case error {min_worst_error(t, ref, f, m, lim, (0.0, 0.0)):.2f} m")
    print(f"  start on xi_d(0) with its velocity:    min worst-case error {min_worst_error(t, ref, f, m, lim, v_ref0):.2f} m")
    left, t_catch, lag = entry(np.asarray(v_ref0, float), np.asarray(trial.ref_at(0.0)[2][:2], float),
                               f[0, :2], m, float(lim[0]))
    print(f"  entry: |d_xy(0)| {np.hypot(*f[0, :2]):.2f} N against {lim[0]:.2f} N of horizontal thrust at the limit "
          f"({left:.2f} N left); the {np.hypot(*v_ref0):.1f} m/s step is caught up in {t_catch:.2f} s at best "
          f"while following the turn (eq. 71 pushes along the path), {lag:.2f} m of lag")
    for h in args.horizon:
        rh = receding_horizon(t, ref, f, m, lim, h, args.replan)
        print(f"  causal: receding horizon {h:g} s, replanned every {args.replan:g} s, disturbance frozen "
              f"at its present value: worst-case error {rh:.2f} m")
    spare = (lim - np.hypot(f[:, 0], f[:, 1])) / m
    for a, b in ((0, 5), (5, 15), (15, 30), (30, 40)):
        s = (t >= a) & (t < b)
        print(f"  t {a:2d}-{b:2d} s: horizontal acceleration left after cancelling eq. 71: "
              f"min {spare[s].min():.2f}, mean {spare[s].mean():.2f} m/s² (the spiral needs {need:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
