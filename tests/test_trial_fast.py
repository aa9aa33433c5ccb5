"""A short fast-mode trial end to end: real sim + real GroundStation + MAVLink bytes in one process.

`gcs trial` writes a schema-valid results.json, the Markdown/CSV tables, the PNG plots and one
readable tlog per run; the run is deterministic for a seed; a campaign reports every seed.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main as gcs_main
from gcs.trials.config import load_trial
from gcs.trials.fast import run_fast
from gcs.trials.report import validate_results
from tests.trial_files import short_gust_trial

SHORT = short_gust_trial("short_wind", ["px4_cascade", "pi_eso"], gust_s=(10.0, 16.0), duration_s=20.0,
                         settle_s=8.0)


@pytest.fixture(scope="module")
def short_trial(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("trial") / "short_wind.toml"
    path.write_text(SHORT)
    return path


def test_gcs_trial_writes_results_tables_plots_and_tlogs(short_trial, tmp_path, capsys):
    out = tmp_path / "out"
    code = gcs_main(["trial", str(short_trial), "--controllers", "px4_cascade,pi_eso", "--out", str(out),
                     "--jobs", "1", "--quiet"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    doc = json.loads((out / "results.json").read_text())
    assert validate_results(doc) == []
    assert doc["trial"] == "short_wind"
    assert [r["controller"] for r in doc["runs"]] == ["px4_cascade", "pi_eso"]
    for run in doc["runs"]:
        assert run["sim_s"] == pytest.approx(20.0)
        assert run["wall_s"] > 0
        assert run["extra"]["label"] == run["controller"] and run["extra"]["mode"] == "fast"
        assert run["extra"]["landing"].startswith("landed and disarmed")   # take off, hold, land, disarm
    cascade = doc["runs"][0]["metrics"]
    # the gust pushes the vehicle along +y: there the error is largest (and not zero)
    assert cascade["max_cm"][1] > 1.0 and cascade["max_cm"][1] > 3 * max(cascade["max_cm"][0], cascade["max_cm"][2])
    assert not doc["runs"][0]["crashed"]
    pi_eso = doc["runs"][1]["metrics"]
    assert pi_eso["rmse_force_est_N"] is not None and pi_eso["rmse_force_est_N"] > 0
    # tables: one row per controller; CSV one line per run
    md = (out / "table.md").read_text()
    assert "| px4_cascade |" in md and "| pi_eso |" in md
    assert len((out / "table.csv").read_text().strip().splitlines()) == 3
    # plots
    for name in ("position_error.png", "force_estimate.png", "error_bars.png"):
        data = (out / name).read_bytes()
        assert data[:4] == b"\x89PNG" and len(data) > 5000
    # tlogs: one per run, readable by pymavlink, both directions present
    from pymavlink import mavutil
    for label in ("px4_cascade", "pi_eso"):
        tlog = out / "tlogs" / f"{label}_seed1.tlog"
        assert tlog.stat().st_size > 10_000
        conn = mavutil.mavlink_connection(str(tlog))
        types = set()
        while True:
            msg = conn.recv_match()
            if msg is None:
                break
            types.add(msg.get_type())
        assert {"LOCAL_POSITION_NED", "SET_ATTITUDE_TARGET", "HEARTBEAT"} <= types
    # the printed table names every controller and the output folder
    assert "px4_cascade" in printed.out and str(out) in printed.out


def test_fast_run_is_deterministic_and_seed_dependent(short_trial):
    cfg = load_trial(short_trial).select(["px4_cascade"]).with_duration(14.0)
    a = run_fast(cfg, cfg.entries[0], 1)
    b = run_fast(cfg, cfg.entries[0], 1)
    c = run_fast(cfg, cfg.entries[0], 2)
    np.testing.assert_array_equal(a.record.position_ned, b.record.position_ned)
    assert a.metrics.max_cm == b.metrics.max_cm
    assert not np.array_equal(a.record.position_ned, c.record.position_ned)
    # scored on the sim's truth while the station flew on its (delayed, noisy) measurements
    assert not np.array_equal(a.record.position_ned[-100:], a.record.measured_ned[-100:])
    assert np.nanmax(np.abs(a.record.position_ned[-100:] - a.record.measured_ned[-100:])) < 0.05


def test_campaign_over_seeds_in_parallel_reports_mean_and_std(short_trial, tmp_path, capsys):
    out = tmp_path / "camp"
    code = gcs_main(["trial", str(short_trial), "--controllers", "px4_cascade", "--seeds", "2",
                     "--duration", "12", "--out", str(out), "--no-plots"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads((out / "results.json").read_text())
    assert [r["seed"] for r in doc["runs"]] == [1, 2]
    assert "2/2" in captured.err                      # the progress bar went to stderr
    assert "±" in (out / "table.md").read_text()     # mean ± std over the two seeds


def test_unknown_controller_is_bad_input(short_trial, tmp_path, capsys):
    assert gcs_main(["trial", str(short_trial), "--controllers", "no_such_law", "--out", str(tmp_path / "x")]) == 2
    assert "--controllers: unknown controller or run label 'no_such_law'" in capsys.readouterr().err
