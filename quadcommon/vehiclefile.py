"""The vehicle file (``configs/vehicles/*.toml``) as a document: preset lookup and ``base`` inheritance.

A vehicle file describes one quadrotor for both sides: the simulator builds its physical model from
all of it (plant_sim.params.VehicleParams) and the ground station reads what a station knows of the
vehicle (gcs.control.vehicle_model.VehicleModel). Each side interprets its own keys; the document
itself (which file, which base it inherits, how the tables merge) is resolved here, once.
"""

from __future__ import annotations

import copy
from pathlib import Path

from quadcommon.configfile import Section, load_toml, resolve_config


def _merge_tables(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``: tables merge key by key, anything else (lists too) replaces."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge_tables(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_vehicle_file(path: Path, depth: int = 0) -> Section:
    """Parse a vehicle file; ``base = "other_vehicle"`` inherits that file's tables (this file wins).

    A variant (e.g. ``mk_quad_px4default``) then states only what differs from its base.
    """
    root = load_toml(path)
    if not root.has("base"):
        return root
    base_name = root.raw("base")
    if not isinstance(base_name, str) or not base_name:
        raise root.error("base", f"must be a vehicle name or file (got {base_name!r})")
    if depth > 4:
        raise root.error("base", "vehicle inheritance is nested too deep (a cycle?)")
    base_ref = Path(path).parent / base_name if base_name.endswith(".toml") else base_name
    base_path = resolve_config(base_ref, "vehicles")
    if Path(base_path).resolve() == Path(path).resolve():
        raise root.error("base", "a vehicle cannot be its own base")
    base = load_vehicle_file(Path(base_path), depth + 1)
    own = {k: v for k, v in root.as_dict().items() if k != "base"}
    return Section(_merge_tables(base.as_dict(), own), Path(path), "")


def vehicle_document(name_or_path: str | Path) -> tuple[dict, Path]:
    """The vehicle file as a plain dict with its ``base`` inheritance resolved, and its path."""
    path = Path(resolve_config(name_or_path, "vehicles"))
    return copy.deepcopy(load_vehicle_file(path).as_dict()), path


__all__ = ["load_vehicle_file", "vehicle_document"]
