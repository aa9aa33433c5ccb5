"""Sweep throughput on Dask: points per second with 1 and 2 LocalCluster workers.

    python bench/sweep_speed.py [--points 8] [--duration 30]

A small grid (uplink delay × pi/pi_do, one seed) of the hover_wind trial, fast mode, each run
``--duration`` simulated seconds; every run starts from an empty folder (no resumed points). The
cluster start-up is timed apart from the runs. Last line: ``sweep_speed_pps: 1w=… 2w=…``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from gcs.trials.sweep import grid, load_sweep, run_sweep


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=8, help="grid points (even: delays × 2 controllers)")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated s per run")
    args = ap.parse_args()
    n_delays = max(1, args.points // 2)
    delays = [round(10.0 * k, 1) for k in range(n_delays)]
    text = (f'name = "bench"\ntrial = "hover_wind"\ncontrollers = ["pi", "pi_do"]\nseeds = 1\n'
            f'duration_s = {args.duration}\n\n[[axis]]\nname = "uplink_delay_ms"\nvalues = {delays}\n'
            f'set = {{ "link.uplink_delay_ms" = "$" }}\n')
    rates = {}
    with tempfile.TemporaryDirectory(prefix="sweep-bench-") as tmp:
        path = Path(tmp) / "bench.toml"
        path.write_text(text.replace("'", ""))
        cfg = load_sweep(path)
        n = len(grid(cfg))
        for workers in (1, 2):
            out = Path(tmp) / f"out{workers}"
            t0 = time.monotonic()
            summary = run_sweep(cfg, out, workers=workers)
            wall = time.monotonic() - t0
            assert summary["ran"] == n and not summary["failed"], summary
            rates[workers] = n / summary["wall_s"]
            print(f"workers={workers}: {n} points ({args.duration:g} s each) in {summary['wall_s']:.1f} s "
                  f"(cluster start + warm-up {summary.get('startup_s', 0):.1f} s; {wall:.1f} s total): "
                  f"{rates[workers]:.2f} points/s")
    print(f"sweep_speed_pps: 1w={rates[1]:.2f} 2w={rates[2]:.2f} (×{rates[2] / rates[1]:.2f})")


if __name__ == "__main__":
    main()
