"""results.json schema, tables and plots, from synthetic runs (no simulator involved)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from gcs.trials import metrics as M
from gcs.trials.report import (RunResult, aggregate, results_document, table_rows, validate_results,
                               write_outputs)


def synthetic_run(label: str, controller: str, seed: int, amp_y: float, with_estimate: bool) -> RunResult:
    t = np.arange(0.0, 30.0, 0.02)
    n = t.size
    ref = np.tile([0.0, 0.0, -1.0], (n, 1))
    err = np.zeros((n, 3))
    err[:, 1] = amp_y * np.exp(-((t - 15.0) ** 2))
    f_true = np.zeros((n, 3))
    f_true[(t > 10) & (t < 20), 1] = 1.2
    f_est = np.full((n, 3), np.nan)
    if with_estimate:
        f_est = f_true + 0.1
    rec = M.TrialRecord(t=t, position_ned=ref + err, reference_ned=ref, q_wxyz=np.tile([1.0, 0, 0, 0], (n, 1)),
                        rotor_thrust_N=np.full((n, 4), 3.68), landed=np.zeros(n, dtype=bool),
                        force_true_ned_N=f_true, force_est_ned_N=f_est, torque_true_frd_Nm=np.zeros((n, 3)),
                        torque_est_frd_Nm=np.full((n, 3), np.nan),
                        force_cmd_ned_N=np.tile([0.0, 0.0, -14.7], (n, 1)))
    metrics, crash = M.score(rec, (5.0, 30.0), 1.5)
    return RunResult(controller, label, seed, crash is not None, 30.0, 0.2, metrics, crash, None, rec)


@pytest.fixture
def runs():
    return [synthetic_run("pi", "pi", 1, 0.15, False), synthetic_run("pi", "pi", 2, 0.17, False),
            synthetic_run("pi_eso", "pi_eso", 1, 0.08, True), synthetic_run("pi_eso", "pi_eso", 2, 0.09, True)]


def test_results_document_is_valid_and_exactly_the_schema(runs):
    doc = json.loads(json.dumps(results_document("synthetic", runs)))
    assert validate_results(doc) == []
    run = doc["runs"][0]
    assert set(run) == {"controller", "seed", "crashed", "sim_s", "wall_s", "metrics", "extra"}
    assert run["metrics"]["max_cm"][1] == pytest.approx(15.0, rel=1e-3)
    assert run["metrics"]["rmse_force_est_N"] is None
    assert doc["runs"][2]["metrics"]["rmse_force_est_N"] == pytest.approx(0.1 * np.sqrt(3), rel=1e-6)


def test_validator_catches_schema_breaks(runs):
    doc = json.loads(json.dumps(results_document("synthetic", runs)))
    doc["runs"][0]["label"] = "pi"                      # extras must live in "extra"
    del doc["runs"][1]["metrics"]["vtf"]
    doc["runs"][2]["metrics"]["max_cm"] = [1.0, 2.0]
    doc["runs"][3]["seed"] = "1"
    problems = validate_results(doc)
    assert any("unexpected keys ['label']" in p for p in problems)
    assert any("runs[1].metrics keys" in p for p in problems)
    assert any("runs[2].metrics.max_cm" in p for p in problems)
    assert any("runs[3].seed" in p for p in problems)


def test_aggregate_mean_std_and_ratio_against_pi(runs):
    aggs = aggregate(runs)
    assert [a.label for a in aggs] == ["pi", "pi_eso"]
    assert aggs[0].mean["max_cm"][1] == pytest.approx(16.0, rel=1e-3)
    assert aggs[0].std["max_cm"][1] == pytest.approx(1.0, rel=1e-3)
    header, rows = table_rows(aggs)
    ratio_col = header.index("MaxAE_y / PI")
    assert rows[0][ratio_col] == "1.00"
    assert float(rows[1][ratio_col]) == pytest.approx(8.5 / 16.0, abs=0.01)
    assert "±" in rows[0][header.index("MaxAE x y z (cm)")]


def test_write_outputs_and_plots(tmp_path, runs):
    from gcs.trials.plots import write_plots

    paths = write_outputs(tmp_path, "synthetic", runs)
    doc = json.loads(paths["results"].read_text())
    assert validate_results(doc) == [] and len(doc["runs"]) == 4
    md = paths["table_md"].read_text()
    assert "| pi_eso | 2 |" in md
    rows = list(csv.DictReader(paths["table_csv"].open()))
    assert len(rows) == 4 and float(rows[0]["max_y_cm"]) == pytest.approx(15.0, rel=1e-3)
    written = write_plots(tmp_path, runs, (5.0, 30.0), "synthetic")
    names = {p.name for p in written}
    assert names == {"position_error.png", "force_estimate.png", "error_bars.png"}
    for p in written:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


def test_reproduction_document_sets_ours_beside_the_paper_with_ratios_and_verdicts(tmp_path):
    from gcs.trials.reproduce import build_document

    # PI hits the paper's 15.63 cm; pi_do halves it (paper ratio 0.63 -> agrees);
    # pi_eso only reaches 0.90 of PI (paper 0.55 -> differs, with a reason)
    runs = [synthetic_run("pi", "pi", 1, 0.1563, False), synthetic_run("pi_do", "pi_do", 1, 0.0985, True),
            synthetic_run("pi_eso", "pi_eso", 1, 0.1407, True)]
    out = tmp_path / "hover_wind"
    write_outputs(out, "hover_wind", runs)
    doc = build_document({"hover_wind": out}, seeds=1, command="test", wall_s=None)
    assert "| PI (I) | paper | 0.94 3.58 0.53 | 1.13 5.25 0.72 | 2.81 15.63 2.67 | 1.00 | |" in doc
    lines: dict[str, str] = {}
    for line in doc.splitlines():   # first occurrence: the comparison table (the diagnostics table follows)
        if line.startswith("| `"):
            lines.setdefault(line.split("|")[1].strip(), line)
    assert "calibrated (0 % off 15.63 cm)" in lines["`pi`"]
    assert "| 0.63 | agrees |" in lines["`pi_do`"]
    assert "| 0.90 | **differs** |" in lines["`pi_eso`"]
    assert "- `pi_eso`:" in doc and "ratio 0.90 vs 0.55" in doc
    assert "drag_gain" in doc and "| `mrac` | ours | not run |" in doc   # missing rows are said so


def test_reproduce_cli_rebuilds_the_document_from_earlier_runs_and_demo_compares(tmp_path):
    from gcs.trials.demo import paper_comparison
    from gcs.trials.reproduce import main as reproduce_main

    runs = [synthetic_run("pi", "pi", 1, 0.16, False), synthetic_run("pi_do", "pi_do", 1, 0.08, True)]
    write_outputs(tmp_path / "runs" / "hover_wind", "hover_wind", runs)
    doc = tmp_path / "REPRODUCTION.md"
    assert reproduce_main(["--from-runs", str(tmp_path / "runs"), "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert text.startswith("# Reproduction") and "--from-runs" in text and "| `pi_do` | ours (n=1)" in text
    assert reproduce_main(["--from-runs", str(tmp_path / "empty"), "--doc", str(tmp_path / "x.md")]) == 1
    table = paper_comparison(tmp_path / "runs" / "hover_wind" / "results.json")
    line = next(l for l in table.splitlines() if l.startswith("pi_do"))
    assert line.split()[1:] == ["8.00", "9.85", "0.50", "0.63"]


def test_adrc_may_be_held_against_either_paper_run_and_the_rule_is_absolute(tmp_path):
    """ADRC has two paper runs (Table I ratio 1.02, Table III 0.48): a ratio of 0.95 agrees with
    Table I, so the Table III row says so instead of listing a difference; the rule is ±0.15 on the
    ratio (absolute), so PI + DO at 0.76 against the paper's 0.63 agrees and 0.80 differs."""
    from gcs.trials.reproduce import build_document

    runs = [synthetic_run("pi", "pi", 1, 0.1563, False), synthetic_run("adrc", "adrc", 1, 0.1485, True),
            synthetic_run("pi_do", "pi_do", 1, 0.1188, True), synthetic_run("pi_eso", "pi_eso", 1, 0.1250, True)]
    out = tmp_path / "hover_wind"
    write_outputs(out, "hover_wind", runs)
    doc = build_document({"hover_wind": out}, seeds=1, command="test", wall_s=None)
    adrc = [line for line in doc.splitlines() if line.startswith("| `adrc` | ours")]
    assert len(adrc) == 2 and adrc[0].endswith("| 0.95 | agrees |")
    assert "agrees with the paper's other run" in adrc[1]
    pi_do = next(line for line in doc.splitlines() if line.startswith("| `pi_do` | ours"))
    pi_eso = next(line for line in doc.splitlines() if line.startswith("| `pi_eso` | ours"))
    assert pi_do.endswith("| 0.76 | agrees |") and pi_eso.endswith("| 0.80 | **differs** |")
    assert "- `adrc`:" not in doc and "- `pi_eso`:" in doc
