"""`gcs sweep SWEEP.toml [--scheduler tcp://HOST:8786] [--out DIR]`: a grid of trial runs on Dask.

A sweep file names a base trial and the axes of a grid over *any* of its keys; every grid point ×
controller × seed is one fast-mode run, one Dask task (``pip install 'quad-gcs[sweep]'``)::

    name = "wind_speed"
    trial = "hover_wind"              # preset name or path (relative to this file)
    controllers = ["pi", "pi_do"]     # default: the trial's list (an axis of its own)
    seeds = 3                         # seeds per point: the trial's base seed + 0..N-1 (or a list)
    duration_s = 80.0                 # optional override of the trial's duration

    [[axis]]
    name = "wind_speed_mps"           # the column in the merged table, the x of the plots
    values = [0, 2, 4, 6, 8]
    # what one value sets, as dotted paths into the trial document (numbers index lists); "$" is the
    # value, "$*K" the value times K. ``vehicle.KEY`` paths that the trial's [vehicle] table does not
    # know (e.g. vehicle.rotors.esc_tau_up_s) go into a derived vehicle file (base = the trial's).
    set = { "wind.parts.0.velocity_ned_mps" = [0.0, "$", 0.0] }

Scheduling: an embedded ``distributed.LocalCluster`` (one single-threaded worker process per core,
``--workers N``) unless ``--scheduler tcp://HOST:PORT`` names a running one (``dask scheduler`` /
``dask worker tcp://HOST:PORT`` with quad-gcs installed on every worker). Tasks carry the trial
document, not paths, so workers need no shared file system.

Output folder (resumable: a point whose ``points/<id>.json`` exists is not run again):
``points/<id>.json`` (the run's results.json entry + its coordinates), ``series/<id>.parquet`` (the
run's time series, ``gcs.trials.data.SERIES_COLUMNS`` + the axis columns), then, merged:
``sweep.csv`` / ``sweep.parquet`` (one row per run: axes, controller, seed, flattened metrics),
``series.parquet`` (every run's series), ``summary.md`` (mean ± std over seeds per point), and one
PNG per metric against each swept axis (``plot_<metric>_vs_<axis>.png``, a line per controller,
the band ±1 std over seeds when n > 1).

This module is the command; the concepts are one module each: :mod:`gcs.trials.sweep_grid` (the
file, the grid, each point's documents), :mod:`gcs.trials.sweep_tasks` (the tasks on Dask) and
:mod:`gcs.trials.sweep_merge` (the merged table, summary and plots). Their names stay importable here.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from gcs.trials.sweep_grid import (SPECIAL_AXES, Axis, Point, SweepConfig, grid, load_documents, load_sweep,
                                   point_documents, trial_config)
from gcs.trials.sweep_merge import PLOTTED, merge, plot_sweep
from gcs.trials.sweep_tasks import done_ids, run_point, run_sweep, tasks_for
from quadcommon.configfile import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", help="sweep file (configs/sweeps/*.toml) or preset name, e.g. wind_speed")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="a running Dask scheduler (default: an embedded LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="LocalCluster worker processes (default: one per core)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default runs/sweep-<name>); run again to resume")
    p.add_argument("--limit", type=int, default=None, metavar="N", help="run at most N new points (then stop)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    if args.scheduler is not None and not re.fullmatch(r"(tcp|tls|inproc|ws|wss)://\S+", args.scheduler):
        raise ConfigError("--scheduler", None, f"must be a Dask address like tcp://HOST:8786, got {args.scheduler!r}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", None, f"must be >= 1, got {args.workers}")
    cfg = load_sweep(args.sweep)
    out_dir = Path(args.out) if args.out else Path("runs") / f"sweep-{cfg.name}"
    from gcs.trials.cli import check_out_dir

    check_out_dir(out_dir, "--out" if args.out else "output folder")
    n = len(grid(cfg))
    print(f"gcs sweep {cfg.name}: {n} run(s) = "
          + " × ".join([f"{len(a.values)} {a.name}" for a in cfg.axes]
                       + [f"{len(cfg.controllers)} controller(s)", f"{len(cfg.seeds)} seed(s)"])
          + f" on {args.scheduler or 'an embedded LocalCluster'}; results in {out_dir}", flush=True)
    try:
        summary = run_sweep(cfg, out_dir, scheduler=args.scheduler, workers=args.workers,
                            progress=None if args.quiet else sys.stderr, limit=args.limit)
    except (OSError, TimeoutError) as exc:
        print(f"gcs sweep: cannot reach the Dask scheduler {args.scheduler}: {exc}", file=sys.stderr)
        return 1
    table = merge(out_dir, cfg)
    print(f"gcs sweep {cfg.name}: ran {summary['ran']}, kept {summary['skipped']} finished, "
          f"failed {len(summary['failed'])}, in {summary['wall_s']:.1f} s; {len(table)} run(s) in {out_dir / 'sweep.csv'}",
          flush=True)
    for f in summary["failed"]:
        print(f"gcs sweep: point failed: {f}", file=sys.stderr)
    return 1 if summary["failed"] or table.empty else 0


__all__ = ["PLOTTED", "SPECIAL_AXES", "Axis", "Point", "SweepConfig", "add_arguments", "done_ids", "grid",
           "load_documents", "load_sweep", "merge", "plot_sweep", "point_documents", "run", "run_point", "run_sweep",
           "tasks_for", "trial_config"]
