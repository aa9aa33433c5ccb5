"""Trial data for analysis: per-run time series as Parquet, and campaigns loaded into pandas.

A trial folder (``gcs trial … --out DIR``, ``gcs demo``) holds ``results.json`` and, per run, its time
series ``DIR/series/<label>_seed<k>.parquet`` (the path is in the run's ``extra.series``). One call
loads it all::

    from gcs.trials.data import load_campaign
    runs, series = load_campaign("runs/demo-20261216-120000")      # or a folder of such folders
    runs.groupby("label")["max_y_cm"].agg(["mean", "std"])
    pi = series[(series.label == "pi") & (series.seed == 1)]
    pi.plot(x="t_s", y=["pos_true_e_m", "pos_ref_e_m"])

``runs`` has one row per run: trial, folder, label, controller, seed, crashed, sim_s, wall_s, the
metrics flattened per axis (``mae_x_cm`` … ``max_z_cm``, ``ise``, ``itae``, ``mia_deg``, ``vtf``,
``rmse_force_est_N``, ``rmse_torque_est_Nm``), the run's scalar extras (``effort_N``,
``quiet_rms_cm_y``, ``mode``, …) and the file's ``schema_version``, ``version`` and ``commit``.
``series`` has one row per station tick (50 Hz) and run, with the columns of :data:`SERIES_COLUMNS`
plus ``folder``. Column names carry their unit (``_m``, ``_mps``, ``_N``, ``_Nm``, ``_s``; ``_norm``
is 0..1); axes ``n e d`` are the world NED frame, ``f r d`` the body FRD frame.

Writing needs ``pyarrow`` (a dependency of the package); loading also needs ``pandas`` (the ``data``
extra: ``pip install 'quad-gcs[data]'``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

SERIES_DIR = "series"

NED = ("n", "e", "d")
FRD = ("f", "r", "d")
QUAT = ("w", "x", "y", "z")


def _vec(prefix: str, axes: Iterable[str], unit: str) -> list[str]:
    return [f"{prefix}_{a}_{unit}" if unit else f"{prefix}_{a}" for a in axes]


#: Column name -> meaning, in file order. Vectors are one column per axis.
SERIES_COLUMNS: dict[str, str] = {
    "label": "run label (table/plot name)",
    "controller": "registry controller name",
    "seed": "run seed",
    "t_s": "simulated time, s (one row per 50 Hz station tick)",
    **{c: "true position (sim ground truth), world NED, m" for c in _vec("pos_true", NED, "m")},
    **{c: "position the station measured (mocap via LOCAL_POSITION_NED, delayed), NED, m"
       for c in _vec("pos_meas", NED, "m")},
    **{c: "position reference tracked, NED, m" for c in _vec("pos_ref", NED, "m")},
    **{c: "true velocity, NED, m/s (NaN when the runner did not record it)" for c in _vec("vel_true", NED, "mps")},
    **{c: "true attitude quaternion, body FRD -> world NED" for c in _vec("att_q", QUAT, "")},
    **{c: "commanded world force u_T = u_t + u_d (seed 003 eq. 6), NED, N" for c in _vec("u_T", NED, "N")},
    **{c: "estimated disturbance force F_hat_d (u_d = -F_hat_d), NED, N; NaN without an estimator"
       for c in _vec("F_hat_d", NED, "N")},
    **{c: "true disturbance force on the vehicle (drag in wind + injected), NED, N"
       for c in _vec("F_d_true", NED, "N")},
    **{c: "true disturbance torque, body FRD, N m" for c in _vec("tau_d_true", FRD, "Nm")},
    **{c: "onboard attitude ESO's torque estimate, body FRD, N m; NaN when off"
       for c in _vec("tau_hat_d", FRD, "Nm")},
    **{c: "attitude setpoint sent (SET_ATTITUDE_TARGET), body FRD -> NED; NaN when not recorded"
       for c in _vec("sp_q", QUAT, "")},
    "sp_thrust_norm": "normalized collective thrust sent, 0..1; NaN when not recorded",
    **{f"rotor_thrust_{i}_N": f"rotor {i} thrust (PX4 quad-X order), N" for i in range(1, 5)},
    **{c: "wind velocity at the vehicle, NED, m/s" for c in _vec("wind", NED, "mps")},
    "fans_on": "the trial's fan schedule says on (wind 'schedule' parts, t_on_s <= t < t_off_s)",
    "landed": "the sim's ground-contact flag",
}


# --- the trial's events (fans), from its config ----------------------------------------------------

def fan_intervals(wind: dict[str, Any] | None, duration_s: float = math.inf) -> list[tuple[float, float]]:
    """(t_on, t_off) of every fan schedule in a trial's raw ``[wind]`` table, clipped to the run.

    A schedule part is ``kind = "schedule"`` with ``t_on_s`` / ``t_off_s`` (either may be absent:
    on from the start / until the end); ``sum`` winds are searched part by part.
    """
    out: list[tuple[float, float]] = []

    def walk(table: Any) -> None:
        if not isinstance(table, dict):
            return
        kind = table.get("kind")
        if kind == "schedule":
            v = table.get("velocity_ned_mps", [1.0])
            if isinstance(v, list) and not any(isinstance(x, (int, float)) and x != 0 for x in v):
                return   # a schedule of zero wind is no fan
            on = table.get("t_on_s")
            off = table.get("t_off_s")
            t0 = float(on) if isinstance(on, (int, float)) else 0.0
            t1 = float(off) if isinstance(off, (int, float)) else duration_s
            t1 = min(t1, duration_s)
            if t1 > t0:
                out.append((t0, t1))
        elif kind == "sum":
            for part in table.get("parts", []) or []:
                walk(part)

    walk(wind)
    return sorted(out)


def _config_get(config: Any, key: str, default: Any = None) -> Any:
    if config is None:
        return default
    if isinstance(config, dict):
        return config.get(key, default)
    return getattr(config, key, default)


def trial_fan_intervals(config: Any) -> list[tuple[float, float]]:
    """Fan intervals of a TrialConfig or of its plain-data form (results.json ``config``)."""
    from gcs.trials.schema import WindConfig

    duration = _config_get(config, "duration_s", math.inf)
    wind = _config_get(config, "wind")
    if isinstance(wind, WindConfig):   # a TrialConfig's typed table
        wind = wind.table
    return fan_intervals(wind, float(duration) if duration is not None else math.inf)


# --- writing -------------------------------------------------------------------------------------

def safe_name(label: str) -> str:
    """A label as one file-name component (same rule as the tlog names)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label)


def series_file_name(label: str, seed: int) -> str:
    return f"{safe_name(label)}_seed{int(seed)}.parquet"


def _cols(arr: np.ndarray | None, names: list[str], n: int) -> dict[str, np.ndarray]:
    width = len(names)
    if arr is None:
        arr = np.full((n, width), np.nan)
    arr = np.asarray(arr, dtype=float).reshape(n, width)
    return {name: np.ascontiguousarray(arr[:, k]) for k, name in enumerate(names)}


def series_columns(record: Any, label: str, controller: str, seed: int,
                   fans: list[tuple[float, float]] | None = None) -> dict[str, np.ndarray]:
    """The Parquet columns of one run's record (a TrialRecord, optionally with the export columns)."""
    t = np.asarray(record.t, dtype=float)
    n = t.shape[0]
    get = lambda name: getattr(record, name, None)  # noqa: E731 - older records lack the optional ones
    cols: dict[str, np.ndarray] = {
        "label": np.array([label] * n, dtype=object),
        "controller": np.array([controller] * n, dtype=object),
        "seed": np.full(n, int(seed), dtype=np.int64),
        "t_s": t,
    }
    cols.update(_cols(record.position_ned, _vec("pos_true", NED, "m"), n))
    cols.update(_cols(get("measured_ned"), _vec("pos_meas", NED, "m"), n))
    cols.update(_cols(record.reference_ned, _vec("pos_ref", NED, "m"), n))
    cols.update(_cols(get("velocity_ned"), _vec("vel_true", NED, "mps"), n))
    cols.update(_cols(record.q_wxyz, _vec("att_q", QUAT, ""), n))
    cols.update(_cols(record.force_cmd_ned_N, _vec("u_T", NED, "N"), n))
    cols.update(_cols(record.force_est_ned_N, _vec("F_hat_d", NED, "N"), n))
    cols.update(_cols(record.force_true_ned_N, _vec("F_d_true", NED, "N"), n))
    cols.update(_cols(record.torque_true_frd_Nm, _vec("tau_d_true", FRD, "Nm"), n))
    cols.update(_cols(record.torque_est_frd_Nm, _vec("tau_hat_d", FRD, "Nm"), n))
    cols.update(_cols(get("setpoint_q_wxyz"), _vec("sp_q", QUAT, ""), n))
    sp_thrust = get("setpoint_thrust")
    cols["sp_thrust_norm"] = (np.full(n, np.nan) if sp_thrust is None
                              else np.asarray(sp_thrust, dtype=float).reshape(n))
    cols.update(_cols(record.rotor_thrust_N, [f"rotor_thrust_{i}_N" for i in range(1, 5)], n))
    cols.update(_cols(get("wind_ned"), _vec("wind", NED, "mps"), n))
    on = np.zeros(n, dtype=bool)
    for t0, t1 in fans or []:
        on |= (t >= t0) & (t < t1)
    cols["fans_on"] = on
    cols["landed"] = np.asarray(record.landed, dtype=bool).reshape(n)
    assert list(cols) == list(SERIES_COLUMNS), "SERIES_COLUMNS and series_columns() disagree"
    return cols


def have_pyarrow() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_series(path: Path, columns: dict[str, np.ndarray], metadata: dict[str, Any] | None = None) -> Path:
    """Write one run's columns as a Parquet file (zstd); ``metadata`` goes into the file's key-value
    metadata as JSON (``quad_gcs``), with the column descriptions."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for name, values in columns.items():
        if values.dtype == object:
            arrays[name] = pa.array(list(values), type=pa.string()).dictionary_encode()
        else:
            arrays[name] = pa.array(values)
    table = pa.table(arrays)
    meta = {"columns": {k: SERIES_COLUMNS.get(k, "") for k in columns}, **(metadata or {})}
    table = table.replace_schema_metadata({b"quad_gcs": json.dumps(meta, allow_nan=False).encode()})
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp, compression="zstd")
    tmp.replace(path)
    return path


# --- loading -------------------------------------------------------------------------------------

def _pandas():
    try:
        import pandas as pd
    except ImportError:
        raise ImportError("loading trial data needs pandas: pip install 'quad-gcs[data]' (or pandas)") from None
    return pd


def results_files(path: str | Path) -> list[Path]:
    """The results.json files under ``path`` (a results.json, a trial folder, or a folder of them)."""
    path = Path(path)
    if path.is_file():
        return [path]
    if (path / "results.json").is_file():
        return [path / "results.json"]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such file or folder")
    return sorted(p for p in path.rglob("results.json") if p.is_file())


def run_row(doc: dict[str, Any], run: dict[str, Any], folder: str) -> dict[str, Any]:
    """One flat row of ``runs``: identity, outcome, metrics per axis, scalar extras, provenance."""
    extra = run.get("extra") or {}
    row: dict[str, Any] = {"trial": doc.get("trial"), "folder": folder,
                           "label": extra.get("label", run.get("controller")), "controller": run.get("controller"),
                           "seed": run.get("seed"), "crashed": run.get("crashed"),
                           "sim_s": run.get("sim_s"), "wall_s": run.get("wall_s")}
    for key, value in (run.get("metrics") or {}).items():
        if isinstance(value, list) and len(value) == 3:
            stem, unit = key.rsplit("_", 1) if "_" in key else (key, "")
            for axis, v in zip("xyz", value):
                row[f"{stem}_{axis}_{unit}" if unit else f"{stem}_{axis}"] = v
        else:
            row[key] = value
    for key, value in extra.items():
        if key in ("label",) or key in row:
            continue
        if value is None or isinstance(value, (bool, int, float, str)):
            row[key] = value
    row["schema_version"] = doc.get("schema_version", 1)
    row["version"] = doc.get("version")
    row["commit"] = doc.get("commit")
    return row


def load_results(path: str | Path) -> dict[str, Any]:
    with Path(path).open(encoding="utf-8") as fh:
        return json.load(fh)


def load_series(path: str | Path):
    """One run's Parquet time series as a pandas DataFrame."""
    pd = _pandas()
    import pyarrow.parquet as pq

    df = pq.read_table(path).to_pandas()
    for col in ("label", "controller"):
        if col in df and isinstance(df[col].dtype, pd.CategoricalDtype):
            df[col] = df[col].astype(str)
    return df


def load_campaign(path: str | Path, *, series: bool = True):
    """Load a trial/campaign folder (or a folder of them) into ``(runs_df, series_df)``.

    ``runs_df``: one row per run (see the module docstring). ``series_df``: every run's time series
    stacked (long format), or an empty frame when ``series`` is False or no run has one (files from
    before schema_version 2). Both have a ``folder`` column (the trial folder, relative to ``path``).
    """
    pd = _pandas()
    root = Path(path)
    base = root if root.is_dir() else root.parent
    rows: list[dict[str, Any]] = []
    frames = []
    for results in results_files(root):
        doc = load_results(results)
        folder = results.parent
        rel = "." if folder == base else str(folder.relative_to(base)) if folder.is_relative_to(base) else str(folder)
        for run in doc.get("runs", []):
            rows.append(run_row(doc, run, rel))
            ref = (run.get("extra") or {}).get("series")
            if series and ref:
                file = folder / ref
                if file.is_file():
                    df = load_series(file)
                    df.insert(0, "folder", rel)
                    frames.append(df)
    runs_df = pd.DataFrame(rows)
    series_df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["folder", *SERIES_COLUMNS])
    return runs_df, series_df
