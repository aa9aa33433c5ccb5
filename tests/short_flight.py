"""A whole offboard flight in fast mode, checked the way the onboard-half tests check it."""

from __future__ import annotations

import numpy as np


def assert_holds_and_lands(cfg, tolerance_m: float, seed: int = 1) -> None:
    """Fly ``cfg``'s first entry (a 20 s trial: take-off, hover, landing) and check it did not crash,
    held every axis within ``tolerance_m`` (m, true position minus reference) over 15–20 s, and landed
    and disarmed at the end."""
    from gcs.trials.fast import run_fast

    res = run_fast(cfg, cfg.entries[0], seed)
    assert not res.crashed, res.crash_reason
    t = res.record.t
    late = (t > 15.0) & (t < 20.0)
    err = res.record.position_ned[late] - np.array(res.record.reference_ned)[late]
    assert np.nanmax(np.abs(err)) < tolerance_m
    assert str(res.extra["landing"]).startswith("landed and disarmed"), res.extra["landing"]
