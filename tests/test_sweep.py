"""`gcs sweep`: the grid over trial keys, its documents, resumption, the merged table and plots; the
e2e test runs a small sweep on a real `dask scheduler` + `dask worker` as separate processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quadcommon.configfile import ConfigError
from quadcommon.process import free_udp_ports

REPO = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}

SMALL = """
name = "small"
trial = "hover_wind"
controllers = ["pi", "pi_do"]
seeds = 1
duration_s = 14.0

[[axis]]
name = "uplink_delay_ms"
values = [0.0, 40.0]
set = { "link.uplink_delay_ms" = "$" }
"""


def write(tmp_path: Path, text: str, name: str = "small.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_shipped_wind_speed_sweep_is_the_papers_grid():
    from gcs.trials.sweep import grid, load_sweep, point_documents

    cfg = load_sweep("wind_speed")
    assert [a.name for a in cfg.axes] == ["wind_speed_mps"]
    assert cfg.axes[0].values[0] == 0.0 and cfg.axes[0].values[-1] == 8.0
    assert cfg.controllers == ("pi", "pi_do", "pi_eso", "adrc", "mrac", "imrac", "pi_adaptive")
    assert len(cfg.seeds) == 3
    points = grid(cfg)
    assert len(points) == 9 * 7 * 3 and len({p.id for p in points}) == len(points)
    five = next(p for p in points if dict(p.coords)["wind_speed_mps"] == 5.0)
    doc, _ = point_documents(cfg, five)
    assert doc["wind"]["parts"][0]["velocity_ned_mps"] == [0.0, 5.0, 0.0]
    assert doc["wind"]["parts"][1]["sigma_mps"] == pytest.approx([0.4, 0.5, 0.3])   # = hover_wind
    assert doc["controllers"] == [five.controller] and doc["seed"] == five.seed


def test_vehicle_keys_go_into_a_derived_vehicle_file(tmp_path):
    from gcs.trials.sweep import grid, load_sweep, trial_config

    path = write(tmp_path, SMALL.replace('"link.uplink_delay_ms" = "$"', '"vehicle.rotors.esc_tau_up_s" = "$"')
                 .replace("uplink_delay_ms", "esc_tau_s").replace("[0.0, 40.0]", "[0.05, 0.1]"))
    cfg = load_sweep(path)
    p = grid(cfg)[0]
    trial = trial_config(cfg, p, tmp_path / "t")
    from gcs.trials.config import vehicle_params

    assert vehicle_params(trial).esc_tau_up_s == pytest.approx(0.05)


@pytest.mark.parametrize("text, key", [
    (SMALL.replace('trial = "hover_wind"', 'trial = "no_such_trial"'), None),
    (SMALL.replace("link.uplink_delay_ms", "link.no_such_key"), "axis"),
    (SMALL.replace("seeds = 1", "seeds = 0"), "seeds"),
    (SMALL + "\nbogus = 1\n", "bogus"),
])
def test_bad_sweep_files_are_config_errors(tmp_path, text, key):
    from gcs.trials.sweep import load_sweep

    with pytest.raises(ConfigError) as err:
        load_sweep(write(tmp_path, text))
    if key:
        assert key in str(err.value)


def test_sweep_runs_resumes_and_merges_on_a_local_cluster(tmp_path):
    pytest.importorskip("distributed")
    pd = pytest.importorskip("pandas")
    from gcs.trials.sweep import load_sweep, merge, run_sweep

    cfg = load_sweep(write(tmp_path, SMALL))
    out = tmp_path / "out"
    first = run_sweep(cfg, out, workers=1, limit=3)
    assert first["ran"] == 3 and not first["failed"]
    second = run_sweep(cfg, out, workers=1)         # resumes: only the missing point runs
    assert second["skipped"] == 3 and second["ran"] == 1
    table = merge(out, cfg)
    assert len(table) == 4 and set(table["controller"]) == {"pi", "pi_do"}
    assert set(table["uplink_delay_ms"]) == {0.0, 40.0} and "max_y_cm" in table.columns
    assert (out / "plot_max_y_cm_vs_uplink_delay_ms.png").stat().st_size > 1000
    series = pd.read_parquet(out / "series.parquet")
    assert {"uplink_delay_ms", "t_s", "pos_true_e_m", "point_id"} <= set(series.columns)
    assert series["point_id"].nunique() == 4
    # the sweep's run equals the same trial run directly (fast mode is deterministic)
    from gcs.trials.fast import run_fast
    from gcs.trials.sweep import grid, trial_config

    p = grid(cfg)[0]
    trial = trial_config(cfg, p, tmp_path / "direct")
    direct = run_fast(trial, trial.entries[0], p.seed)
    row = table[table["id"] == p.id].iloc[0]
    assert row["max_y_cm"] == pytest.approx(direct.metrics.to_json()["max_cm"][1], rel=1e-9)


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen(argv, cwd=REPO, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


@pytest.mark.e2e
def test_sweep_on_a_real_dask_scheduler_and_worker(tmp_path):
    pytest.importorskip("distributed")
    port, worker_port, nanny_port = free_udp_ports(3)   # UDP-free is a good hint for TCP on loopback
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _start([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                        "--no-dashboard", "--no-show"])
    worker = None
    try:
        worker = _start([sys.executable, "-m", "dask", "worker", address, "--nworkers", "1", "--nthreads", "1",
                         "--host", "127.0.0.1", "--worker-port", str(worker_port), "--nanny-port", str(nanny_port),
                         "--no-dashboard"])
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:   # wait for the worker to register
            try:
                with Client(address, timeout="5s") as c:
                    if c.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, "the dask worker never registered"
            time.sleep(0.5)
        out = tmp_path / "out"
        proc = subprocess.run([sys.executable, "-m", "gcs.cli", "sweep", str(write(tmp_path, SMALL)),
                               "--scheduler", address, "--out", str(out)],
                              cwd=REPO, env=ENV, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "ran 4" in proc.stdout and "4/4" in proc.stderr
        points = [json.loads(f.read_text()) for f in (out / "points").glob("*.json")]
        assert len(points) == 4
        assert {p["pid"] for p in points} and all(p["pid"] != os.getpid() for p in points)
        assert (out / "sweep.csv").read_text().count("\n") == 5
    finally:
        for proc in (worker, scheduler):
            if proc is not None and proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(15)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait(5)
