"""Running a sweep on Dask: one task per grid point (a fast-mode run), resumable from the output folder.

Tasks carry documents, not paths (``tasks_for``), so workers need no shared file system; a finished
point is ``points/<id>.json`` (and its series ``series/<id>.parquet``), and a point on disk is not
run again.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

from gcs.trials.sweep_grid import Point, SweepConfig, grid, load_documents, point_documents


def run_point(task: dict[str, Any]) -> dict[str, Any]:
    """Run one grid point (fast mode) and return its results entry and its series as Parquet bytes.

    ``task``: ``{"id", "coords", "controller", "seed", "trial_doc", "vehicle_over"}`` — documents,
    not paths, so the worker needs no shared file system."""
    from gcs.trials.data import series_columns, trial_fan_intervals
    from gcs.trials.fast import run_fast

    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="gcs-sweep-") as tmp:
        cfg = load_documents(task["trial_doc"], task["vehicle_over"], Path(tmp), "point", task.get("duration_s"))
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
