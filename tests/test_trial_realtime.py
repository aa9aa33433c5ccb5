"""Fast lock-step and `--realtime` (plant-sim serve subprocess over real UDP, free ports) agree.

One short gusty hover, same controller and seed in both modes: MaxAE_y within 10 %.
"""

from __future__ import annotations

import json

import pytest

from gcs.cli import main as gcs_main
from gcs.trials.config import load_trial
from gcs.trials.fast import run_fast
from gcs.trials.report import validate_results
from tests.trial_files import short_gust_trial

SHORT = short_gust_trial("short_gust", ["pi"], gust_s=(9.0, 14.0), duration_s=16.0, settle_s=7.0)


@pytest.mark.e2e
def test_fast_and_realtime_agree_on_maxae_y(tmp_path, capsys):
    trial = tmp_path / "short_gust.toml"
    trial.write_text(SHORT)
    out = tmp_path / "rt"
    code = gcs_main(["trial", str(trial), "--realtime", "--out", str(out), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert code == 0, err
    doc = json.loads((out / "results.json").read_text())
    assert validate_results(doc) == []
    rt = doc["runs"][0]
    assert rt["extra"]["mode"] == "realtime" and not rt["crashed"]
    assert rt["extra"]["landing"].startswith("landed and disarmed")     # a whole flight, like a real one
    assert rt["sim_s"] == pytest.approx(16.0, abs=0.1)
    assert (out / "tlogs" / "pi_seed1.tlog").stat().st_size > 10_000
    assert rt["metrics"]["vtf"] is not None and rt["metrics"]["vtf"] > 0   # rotor thrust from the truth log

    cfg = load_trial(trial)
    fast = run_fast(cfg, cfg.entries[0], 1)
    assert not fast.crashed
    y_fast, y_rt = fast.metrics.max_cm[1], rt["metrics"]["max_cm"][1]
    assert y_fast > 5.0                                     # the gust really moved the vehicle
    assert abs(y_rt - y_fast) <= 0.10 * y_fast, (y_fast, y_rt)
