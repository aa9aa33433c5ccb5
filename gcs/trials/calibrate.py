"""The one calibration of the project: the drag gain that makes `pi` match the paper's MaxAE_y.

    python -m gcs.trials.calibrate [--trial hover_wind] [--target-cm 15.63] [--seeds 1] [--start 1.0]

Runs ``pi`` (tr95 = 3 s) in the trial for a few values of ``[calibration] drag_gain`` and solves for
the gain giving MaxAE_y = target (seed 003 Table I: 15.63 cm), by secant steps on the measured
MaxAE_y (mean over the seeds). It prints the gain; writing it into the trial file is a deliberate,
once-only human step (the comment there says when and how it was chosen). Everything else the
trials produce is then a prediction.
"""

from __future__ import annotations

import argparse
import sys

from gcs.trials.config import TrialConfig, load_trial
from gcs.trials.fast import run_fast

PAPER_PI_MAXAE_Y_CM = 15.63


def maxae_y(cfg: TrialConfig, gain: float, seeds: list[int]) -> float:
    """Mean MaxAE_y (cm) of `pi` over ``seeds`` with ``drag_gain = gain``."""
    c = cfg.with_drag_gain(gain).select(["pi"])
    values = [run_fast(c, c.entries[0], s).metrics.max_cm[1] for s in seeds]
    return sum(values) / len(values)


def solve_gain(cfg: TrialConfig, target_cm: float, seeds: list[int], start: float = 1.0,
               tol: float = 0.02, max_iter: int = 6, log=print) -> float:
    """Secant iteration on gain -> MaxAE_y; stops within ``tol`` (relative) of the target."""
    g0 = start
    y0 = maxae_y(cfg, g0, seeds)
    log(f"drag_gain {g0:.4f}: pi MaxAE_y {y0:.2f} cm")
    g1 = g0 * target_cm / y0 if y0 > 0 else 2.0 * g0   # displacement ~ proportional to the drag force
    for _ in range(max_iter):
        y1 = maxae_y(cfg, g1, seeds)
        log(f"drag_gain {g1:.4f}: pi MaxAE_y {y1:.2f} cm")
        if abs(y1 - target_cm) <= tol * target_cm:
            return g1
        slope = (y1 - y0) / (g1 - g0) if g1 != g0 else 0.0
        g_next = g1 + (target_cm - y1) / slope if slope > 0 else g1 * target_cm / max(y1, 1e-6)
        g0, y0, g1 = g1, y1, max(0.05, min(g_next, 20.0))
    return g1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gcs.trials.calibrate", description=__doc__.splitlines()[0])
    parser.add_argument("--trial", default="hover_wind")
    parser.add_argument("--target-cm", type=float, default=PAPER_PI_MAXAE_Y_CM)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--start", type=float, default=1.0,
                        help="first drag gain tried (default 1.0: the vehicle file's documented drag, i.e. from scratch)")
    args = parser.parse_args(argv)
    cfg = load_trial(args.trial)
    seeds = [cfg.seed + k for k in range(args.seeds)]
    gain = solve_gain(cfg, args.target_cm, seeds, start=args.start)
    print(f"calibrated drag_gain: {gain:.3f}  (set [calibration] drag_gain in {cfg.file})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
