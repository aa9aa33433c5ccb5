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
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import io
import json
import math
import os
import re
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadcommon.configfile import ConfigError, load_toml, resolve_config

SPECIAL_AXES = ("controller", "seed")
#: metrics plotted against each axis: (results.json metric, axis index or None, column name, unit)
PLOTTED = (("max_cm", 1, "max_y_cm", "cm"), ("rms_cm", 1, "rms_y_cm", "cm"), ("mae_cm", 1, "mae_y_cm", "cm"),
           ("mia_deg", None, "mia_deg", "deg"), ("rmse_force_est_N", None, "rmse_force_est_N", "N"))


@dataclass(frozen=True)
class Axis:
    name: str
    values: tuple[Any, ...]
    sets: dict[str, Any] = field(default_factory=dict)   # dotted path -> template


@dataclass(frozen=True)
class SweepConfig:
    name: str
    file: Path
    trial_file: Path
    trial_doc: dict[str, Any]
    axes: tuple[Axis, ...]
    controllers: tuple[str, ...]
    seeds: tuple[int, ...]
    duration_s: float | None


@dataclass(frozen=True)
class Point:
    """One run of the grid: the axis values, the controller, the seed."""

    coords: tuple[tuple[str, Any], ...]
    controller: str
    seed: int

    @property
    def id(self) -> str:
        parts = [f"{k}={_fmt_value(v)}" for k, v in self.coords] + [self.controller, f"seed{self.seed}"]
        readable = re.sub(r"[^A-Za-z0-9_.=+-]", "_", "__".join(parts))[:120]
        digest = hashlib.sha1(json.dumps([self.coords, self.controller, self.seed], default=str).encode()).hexdigest()[:8]
        return f"{readable}__{digest}"


def _fmt_value(v: Any) -> str:
    if isinstance(v, float) and v.is_integer():
        return str(int(v))
    return str(v)


# --- the sweep file -------------------------------------------------------------------------------

def load_sweep(path: str | Path) -> SweepConfig:
    """Read and check a sweep file (ConfigError naming the file, key and reason)."""
    from gcs.trials.config import load_trial

    file = resolve_config(path, "sweeps")
    doc = load_toml(file)
    doc = getattr(doc, "_data", doc)
    known = {"name", "description", "trial", "controllers", "seeds", "duration_s", "axis"}
    for key in doc:
        if key not in known:
            raise ConfigError(file, key, f"unknown key (known: {', '.join(sorted(known))})")
    name = doc.get("name", file.stem)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise ConfigError(file, "name", f"must be a plain name, got {name!r}")
    trial = doc.get("trial")
    if not isinstance(trial, str) or not trial:
        raise ConfigError(file, "trial", "must name the base trial (preset or path)")
    if trial.endswith(".toml") and not Path(trial).is_absolute():
        candidate = (file.parent / trial).resolve()
        trial = str(candidate) if candidate.exists() else trial
    trial_file = resolve_config(trial, "trials")
    base = load_trial(trial_file)                 # the base trial must itself be valid
    trial_doc = _trial_document(trial_file)
    controllers = doc.get("controllers", [e.name for e in base.entries])
    if not isinstance(controllers, list) or not controllers or not all(isinstance(c, str) for c in controllers):
        raise ConfigError(file, "controllers", f"must be a non-empty list of names, got {controllers!r}")
    seeds_raw = doc.get("seeds", 1)
    if isinstance(seeds_raw, bool):
        raise ConfigError(file, "seeds", "must be a count or a list of seeds")
    if isinstance(seeds_raw, int):
        if seeds_raw < 1:
            raise ConfigError(file, "seeds", f"must be >= 1, got {seeds_raw}")
        seeds = tuple(base.seed + k for k in range(seeds_raw))
    elif isinstance(seeds_raw, list) and seeds_raw and all(isinstance(s, int) and s >= 0 for s in seeds_raw):
        seeds = tuple(seeds_raw)
    else:
        raise ConfigError(file, "seeds", f"must be a count or a list of seeds >= 0, got {seeds_raw!r}")
    duration = doc.get("duration_s")
    if duration is not None and not (isinstance(duration, (int, float)) and duration > 0 and math.isfinite(duration)):
        raise ConfigError(file, "duration_s", f"must be > 0 s, got {duration!r}")
    axes = []
    raw_axes = doc.get("axis", [])
    if not isinstance(raw_axes, list):
        raise ConfigError(file, "axis", "must be an array of tables ([[axis]])")
    for i, ax in enumerate(raw_axes):
        where = f"axis[{i}]"
        if not isinstance(ax, dict):
            raise ConfigError(file, where, "must be a table")
        for key in ax:
            if key not in ("name", "values", "set"):
                raise ConfigError(file, f"{where}.{key}", "unknown key (known: name, values, set)")
        aname = ax.get("name")
        if not isinstance(aname, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", aname) or aname in SPECIAL_AXES:
            raise ConfigError(file, f"{where}.name", f"must be an identifier other than controller/seed, got {aname!r}")
        values = ax.get("values")
        if not isinstance(values, list) or not values:
            raise ConfigError(file, f"{where}.values", "must be a non-empty list")
        sets = ax.get("set", {})
        if not isinstance(sets, dict) or not sets:
            raise ConfigError(file, f"{where}.set", "must be a table of dotted trial keys -> templates")
        axes.append(Axis(aname, tuple(values), dict(sets)))
    if len({a.name for a in axes}) != len(axes):
        raise ConfigError(file, "axis", "axis names must be distinct")
    cfg = SweepConfig(name, file, trial_file, trial_doc, tuple(axes), tuple(controllers), seeds,
                      float(duration) if duration is not None else None)
    # every point's trial must load: check the corners of the grid now (bad input -> exit 2)
    with tempfile.TemporaryDirectory(prefix="gcs-sweep-check-") as tmp:
        for point in _corner_points(cfg):
            try:
                trial_config(cfg, point, Path(tmp))
            except ConfigError as exc:
                raise ConfigError(file, f"axis ({dict(point.coords)})", f"the trial does not load: {exc}") from None
    return cfg


def _trial_document(trial_file: Path) -> dict[str, Any]:
    from gcs.trials.config import _load_with_base

    return copy.deepcopy(_load_with_base(trial_file)._data)


def grid(cfg: SweepConfig) -> list[Point]:
    """Every point: the axes' product (first axis outermost) × controllers × seeds."""
    combos: list[tuple[tuple[str, Any], ...]] = [()]
    for ax in cfg.axes:
        combos = [c + ((ax.name, v),) for c in combos for v in ax.values]
    return [Point(c, ctrl, seed) for c in combos for ctrl in cfg.controllers for seed in cfg.seeds]


def _corner_points(cfg: SweepConfig) -> list[Point]:
    firsts = tuple((a.name, a.values[0]) for a in cfg.axes)
    lasts = tuple((a.name, a.values[-1]) for a in cfg.axes)
    return [Point(firsts, cfg.controllers[0], cfg.seeds[0]), Point(lasts, cfg.controllers[-1], cfg.seeds[-1])]


def _fill(template: Any, value: Any) -> Any:
    if isinstance(template, list):
        return [_fill(t, value) for t in template]
    if isinstance(template, str):
        if template == "$":
            return value
        m = re.fullmatch(r"\$\*\s*([-+0-9.eE]+)", template)
        if m:
            return float(value) * float(m.group(1))
    return template


def _set_path(doc: dict[str, Any], path: str, value: Any) -> None:
    parts = path.split(".")
    node: Any = doc
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise KeyError(f"{path}: {part!r} is not an index of a list of {len(node)}")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise KeyError(f"{path}: {'.'.join(parts[:i])} is not a table or list")


def point_documents(cfg: SweepConfig, point: Point) -> tuple[dict[str, Any], dict[str, Any]]:
    """(the trial document of ``point``, the vehicle overrides); ConfigError on a bad key path."""
    doc = copy.deepcopy(cfg.trial_doc)
    vehicle_over: dict[str, Any] = {}
    values = dict(point.coords)
    for ax in cfg.axes:
        for path, template in ax.sets.items():
            value = _fill(template, values[ax.name])
            if path.startswith("vehicle.") and path.split(".", 1)[1] not in ("name", "attitude_eso"):
                vehicle_over[path.split(".", 1)[1]] = value
                continue
            try:
                _set_path(doc, path, value)
            except KeyError as exc:
                raise ConfigError(cfg.file, f"axis {ax.name}.set", str(exc)) from None
    runs = [r for r in doc.get("run", []) if isinstance(r, dict) and r.get("label") == point.controller]
    doc.pop("run", None)
    if runs:                     # a [[run]] variant of the trial, by its label
        doc["run"] = runs
        doc["controllers"] = []
    else:
        doc["controllers"] = [point.controller]
    doc["seed"] = int(point.seed)
    return doc, vehicle_over


def trial_config(cfg: SweepConfig, point: Point, tmp: Path):
    """The TrialConfig of ``point`` (its files written under ``tmp``)."""
    from gcs.trials.config import dumps_toml, load_trial

    doc, vehicle_over = point_documents(cfg, point)
    tmp.mkdir(parents=True, exist_ok=True)
    return _load_documents(doc, vehicle_over, tmp, point.id, cfg.duration_s)


def _load_documents(doc: dict[str, Any], vehicle_over: dict[str, Any], tmp: Path, tag: str,
                    duration_s: float | None = None):
    from gcs.trials.config import dumps_toml, load_trial
    from plant_sim.params import vehicle_document

    if vehicle_over:
        veh = doc.setdefault("vehicle", {})
        vdoc, _ = vehicle_document(veh.get("name", "mk_quad"))
        for path, value in vehicle_over.items():
            _set_path(vdoc, path, value)
        vdoc.pop("base", None)
        vfile = tmp / f"{tag}.vehicle.toml"
        vfile.write_text(dumps_toml(vdoc))
        veh["name"] = str(vfile)
    tfile = tmp / f"{tag}.trial.toml"
    tfile.write_text(dumps_toml(doc))
    cfg = load_trial(tfile)
    if duration_s is not None:
        cfg = cfg.with_duration(float(duration_s))
    return cfg


# --- one task (runs on a Dask worker) -------------------------------------------------------------

def run_point(task: dict[str, Any]) -> dict[str, Any]:
    """Run one grid point (fast mode) and return its results entry and its series as Parquet bytes.

    ``task``: ``{"id", "coords", "controller", "seed", "trial_doc", "vehicle_over"}`` — documents,
    not paths, so the worker needs no shared file system."""
    from gcs.trials.data import series_columns, trial_fan_intervals
    from gcs.trials.fast import run_fast

    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="gcs-sweep-") as tmp:
        cfg = _load_documents(task["trial_doc"], task["vehicle_over"], Path(tmp), "point", task.get("duration_s"))
        entry = next(e for e in cfg.entries if e.label == task["controller"] or e.name == task["controller"])
        result = run_fast(cfg, entry, int(task["seed"]))
    run = result.to_json()
    parquet = None
    if result.record is not None:
        try:
            cols = series_columns(result.record, result.label, result.controller, result.seed,
                                  fans=trial_fan_intervals(cfg))
            parquet = _parquet_bytes(cols, task["coords"])
        except ImportError:
            parquet = None
    return {"id": task["id"], "coords": task["coords"], "controller": task["controller"], "seed": task["seed"],
            "run": run, "series_parquet": parquet, "worker_wall_s": time.monotonic() - t0,
            "host": os.uname().nodename, "pid": os.getpid()}


def _warm_up_worker() -> bool:
    import gcs.station  # noqa: F401
    import gcs.trials.fast  # noqa: F401
    from plant_sim.params import load_vehicle
    from plant_sim.vehicle import SimVehicle

    SimVehicle(load_vehicle("mk_quad")).advance(0.002)
    return True


def _parquet_bytes(cols: dict[str, Any], coords: list) -> bytes:
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    n = len(cols["t_s"])
    arrays = {}
    for name, value in coords:
        arrays[name] = pa.array(np.full(n, value)) if isinstance(value, (int, float)) else \
            pa.array([str(value)] * n, type=pa.string()).dictionary_encode()
    for name, values in cols.items():
        arrays[name] = (pa.array(list(values), type=pa.string()).dictionary_encode()
                        if values.dtype == object else pa.array(values))
    buf = io.BytesIO()
    pq.write_table(pa.table(arrays), buf, compression="zstd")
    return buf.getvalue()


# --- the sweep ------------------------------------------------------------------------------------

def tasks_for(cfg: SweepConfig, points: list[Point]) -> list[dict[str, Any]]:
    out = []
    for p in points:
        doc, vehicle_over = point_documents(cfg, p)
        out.append({"id": p.id, "coords": [list(c) for c in p.coords], "controller": p.controller,
                    "seed": p.seed, "trial_doc": doc, "vehicle_over": vehicle_over, "duration_s": cfg.duration_s})
    return out


def done_ids(out_dir: Path) -> set[str]:
    return {f.stem for f in (out_dir / "points").glob("*.json")}


def _store(out_dir: Path, res: dict[str, Any]) -> None:
    """Keep a finished point on disk (series first, then the json that marks it done)."""
    pq = res.pop("series_parquet", None)
    if pq is not None:
        path = out_dir / "series" / f"{res['id']}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(pq)
        tmp.replace(path)
    path = out_dir / "points" / f"{res['id']}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(res, indent=1, allow_nan=False, default=str))
    tmp.replace(path)


def run_sweep(cfg: SweepConfig, out_dir: Path, *, scheduler: str | None = None, workers: int | None = None,
              progress=None, limit: int | None = None) -> dict[str, Any]:
    """Run every point not yet on disk on Dask; returns ``{"ran", "skipped", "failed": [...], "wall_s"}``."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise RuntimeError("gcs sweep needs Dask: pip install 'quad-gcs[sweep]'") from exc
    from gcs.trials.campaign import ProgressBar

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sweep.json").write_text(json.dumps(
        {"name": cfg.name, "sweep_file": str(cfg.file), "trial_file": str(cfg.trial_file),
         "axes": [{"name": a.name, "values": list(a.values), "set": a.sets} for a in cfg.axes],
         "controllers": list(cfg.controllers), "seeds": list(cfg.seeds), "duration_s": cfg.duration_s},
        indent=1, default=str))
    points = grid(cfg)
    finished = done_ids(out_dir)
    todo = [p for p in points if p.id not in finished]
    if limit is not None:
        todo = todo[:limit]
    summary: dict[str, Any] = {"points": len(points), "skipped": len(points) - len([p for p in points if p.id not in finished]),
                               "ran": 0, "failed": [], "wall_s": 0.0}
    if not todo:
        return summary
    t0 = time.monotonic()
    cluster = None
    if scheduler:
        client = Client(scheduler, timeout="20s")
    else:
        n = workers or min(len(todo), os.cpu_count() or 1)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        client = Client(cluster)
    bar = ProgressBar(len(todo), progress)
    try:
        t_warm = time.monotonic()
        try:   # imports + the sim's numba kernel once per worker, before the clock of the runs starts
            client.run(_warm_up_worker)
        except Exception:  # noqa: BLE001 - an optimisation only
            pass
        summary["startup_s"] = time.monotonic() - t0
        t0 = time.monotonic()
        summary["warmup_s"] = t0 - t_warm
        futures = client.map(run_point, tasks_for(cfg, todo), pure=False, key=[f"sweep-{p.id}" for p in todo])
        by_key = {fut.key: p for fut, p in zip(futures, todo)}
        for fut in as_completed(futures):
            p = by_key[fut.key]
            try:
                res = fut.result()
                _store(out_dir, res)
                summary["ran"] += 1
            except Exception as exc:  # noqa: BLE001 - reported; the sweep goes on
                summary["failed"].append(f"{p.id}: {type(exc).__name__}: {exc}")
            bar.step(p.id.rsplit("__", 1)[0])
            fut.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    summary["wall_s"] = time.monotonic() - t0   # the runs, after the cluster's start-up and warm-up
    return summary


# --- merging and plots ----------------------------------------------------------------------------

def _flat_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in metrics.items():
        if isinstance(value, list) and len(value) == 3:
            base, unit = (key.rsplit("_", 1) + [""])[:2] if key.endswith(("_cm", "_deg", "_N", "_Nm")) else (key, "")
            for axis, v in zip("xyz", value):
                out[f"{base}_{axis}_{unit}" if unit else f"{key}_{axis}"] = v
        else:
            out[key] = value
    return out


def merge(out_dir: Path, cfg: SweepConfig | None = None):
    """One table (pandas DataFrame) of every finished point; writes sweep.csv / sweep.parquet,
    series.parquet, summary.md and the plots."""
    import pandas as pd

    rows = []
    for f in sorted((out_dir / "points").glob("*.json")):
        res = json.loads(f.read_text())
        row = {name: value for name, value in res["coords"]}
        run = res["run"]
        row.update({"controller": res["controller"], "seed": res["seed"], "crashed": run["crashed"],
                    "sim_s": run["sim_s"], "wall_s": run["wall_s"], "id": res["id"]})
        row.update(_flat_metrics(run["metrics"]))
        rows.append(row)
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    axes = [a.name for a in cfg.axes] if cfg is not None else \
        [a["name"] for a in json.loads((out_dir / "sweep.json").read_text())["axes"]]
    table = table.sort_values(axes + ["controller", "seed"], kind="stable").reset_index(drop=True)
    table.to_csv(out_dir / "sweep.csv", index=False)
    try:
        table.to_parquet(out_dir / "sweep.parquet", index=False)
        _merge_series(out_dir)
    except ImportError:
        pass
    _summary_md(out_dir, table, axes)
    plot_sweep(out_dir, table, axes)
    return table


def _merge_series(out_dir: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    files = sorted((out_dir / "series").glob("*.parquet"))
    if not files:
        return
    tables = []
    for f in files:
        t = pq.read_table(f)
        t = t.append_column("point_id", pa.array([f.stem] * t.num_rows, type=pa.string()).dictionary_encode())
        tables.append(t)
    merged = pa.concat_tables([t.cast(tables[0].schema) if t.schema != tables[0].schema else t for t in tables],
                              promote_options="default") if len(tables) > 1 else tables[0]
    pq.write_table(merged, out_dir / "series.parquet", compression="zstd")


def _summary_md(out_dir: Path, table, axes: list[str]) -> None:
    cols = [c for _, _, c, _ in PLOTTED if c in table.columns]
    g = table.groupby(axes + ["controller"], sort=False)[cols]
    mean, std, n = g.mean(), g.std(ddof=1), g.size()
    lines = ["| " + " | ".join(axes + ["controller", "n"] + cols) + " |",
             "|" + "---|" * (len(axes) + 2 + len(cols))]
    for key in mean.index:
        key_t = key if isinstance(key, tuple) else (key,)
        cells = [_fmt_value(v) for v in key_t] + [str(int(n[key]))]
        for c in cols:
            m, s = mean.loc[key, c], std.loc[key, c]
            cells.append("—" if not math.isfinite(m) else (f"{m:.2f}" if n[key] < 2 or not math.isfinite(s)
                                                            else f"{m:.2f} ± {s:.2f}"))
        lines.append("| " + " | ".join(cells) + " |")
    (out_dir / "summary.md").write_text("\n".join(lines) + "\n")


def plot_sweep(out_dir: Path, table, axes: list[str]) -> list[Path]:
    """One PNG per metric against each numeric swept axis; a line per controller (and per value of
    the other axes), mean over seeds, ±1 std band when n > 1."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    written = []
    colors = plt.get_cmap("tab10").colors
    for axis in axes:
        if not pd.api.types.is_numeric_dtype(table[axis]):
            continue
        others = [a for a in axes if a != axis]
        for _, _, col, unit in PLOTTED:
            if col not in table.columns or table[col].isna().all():
                continue
            fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=120)
            groups = table.groupby(others + ["controller"], sort=False) if others else table.groupby("controller", sort=False)
            for i, (key, sub) in enumerate(groups):
                stats = sub.groupby(axis)[col].agg(["mean", "std", "count"]).sort_index()
                label = key if isinstance(key, str) else ", ".join(_fmt_value(k) for k in (key if isinstance(key, tuple) else (key,)))
                c = colors[i % len(colors)]
                ax.plot(stats.index, stats["mean"], marker="o", ms=4, lw=1.6, color=c, label=label)
                band = stats["count"] > 1
                if band.any():
                    s = stats[band]
                    ax.fill_between(s.index, s["mean"] - s["std"], s["mean"] + s["std"], color=c, alpha=0.15, lw=0)
            ax.set_xlabel(axis)
            ax.set_ylabel(f"{col} ({unit})" if not col.endswith(unit) else col)
            ax.grid(alpha=0.3)
            n_seeds = int(table.groupby(axes + ["controller"]).size().max())
            ax.set_title(f"{col} vs {axis}" + (f" (mean ± std over {n_seeds} seeds)" if n_seeds > 1 else ""), fontsize=10)
            ax.legend(fontsize=8, ncol=2, frameon=False)
            fig.tight_layout()
            path = out_dir / f"plot_{col}_vs_{axis}.png"
            fig.savefig(path)
            plt.close(fig)
            written.append(path)
    return written


# --- CLI ------------------------------------------------------------------------------------------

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
