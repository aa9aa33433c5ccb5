"""Reading trial results back (results.json runs) and the statistics and number formats of the tables.

Runs are the plain dicts of results.json (DESIGN.md section 4); statistics are mean and population
std over seeds; ``fmt*`` return the Markdown cells ("–" for a missing value).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def load_runs(results_json: Path) -> list[dict[str, Any]]:
    """The runs of a results.json; each gets ``_dir``, the folder its relative file paths start from."""
    with Path(results_json).open(encoding="utf-8") as fh:
        runs = json.load(fh)["runs"]
    for r in runs:
        r["_dir"] = str(Path(results_json).parent)
    return runs


def by_label(runs: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """The runs grouped by their run label (the controller name when a run has none), in first-seen order."""
    out: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        out.setdefault((r.get("extra") or {}).get("label", r["controller"]), []).append(r)
    return out


def mean_std(values: list[float | None]) -> tuple[float | None, float | None]:
    """Mean and population std of the finite values; (None, None) when there are none."""
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return None, None
    m = sum(vals) / len(vals)
    s = math.sqrt(sum((v - m) ** 2 for v in vals) / len(vals))
    return m, s


def metric_stats(runs: list[dict[str, Any]], key: str, axis: int | None = None) -> tuple[float | None, float | None]:
    """Mean and std over ``runs`` of ``metrics[key]`` (its component ``axis`` 0..2 = x y z for a vector)."""
    vals = []
    for r in runs:
        v = r["metrics"].get(key)
        if axis is not None:
            v = None if v is None else v[axis]
        vals.append(v)
    return mean_std(vals)


def extra_mean(runs: list[dict[str, Any]], key: str) -> float | None:
    """Mean over ``runs`` of ``extra[key]`` (a diagnostic such as ``quiet_rms_cm_y``), None if absent."""
    return mean_std([(r.get("extra") or {}).get(key) for r in runs])[0]


def fmt(v: float | None, digits: int = 2) -> str:
    """A number as a table cell with ``digits`` decimals ("–" if missing or not finite)."""
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}f}"


def fmt_pm(ms: tuple[float | None, float | None], n: int, digits: int = 2) -> str:
    """A (mean, std) cell: "m ± s" over ``n`` > 1 seeds, "m" for one."""
    m, s = ms
    if m is None:
        return "–"
    return f"{m:.{digits}f} ± {s:.{digits}f}" if n > 1 and s is not None else f"{m:.{digits}f}"


def fmt_vec3(runs: list[dict[str, Any]], key: str) -> str:
    """The x y z cells of a per-axis metric over ``runs`` (e.g. ``max_cm``)."""
    n = len(runs)
    return " ".join(fmt_pm(metric_stats(runs, key, i), n) for i in range(3))


def fmt_paper_vec(v: tuple[float, float, float]) -> str:
    """A paper's x y z values as printed."""
    return " ".join(f"{x:g}" for x in v)


def fmt_pct(ours: float | None, paper: float | None) -> str:
    """Our value's relative difference from the paper's, as a signed percentage cell."""
    if ours is None or paper is None or paper == 0:
        return "–"
    return f"{100.0 * (ours - paper) / paper:+.0f} %"
