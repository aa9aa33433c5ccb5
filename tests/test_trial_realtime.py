"""Fast lock-step and `--realtime` (plant-sim serve subprocess over real UDP, free ports) agree.

- One short gusty hover, same controller and seed in both modes: MaxAE_y within 10 %.
- The seven paper controllers (pi, pi_do, pi_eso, adrc, mrac, imrac, pi_adaptive): a trial with
  16 s of still air (no turbulence, scored from 14 s) then a 4 m/s gust, same seed in both modes: MaxAE_y and the
  still-air RMS y agree within 15 % (issue 9 item 8). Real-time runs two at a time (2 cores).
  Real-time figures move with the machine's load (still-air RMS y of imrac 0.172-0.202 cm in five
  runs at load 0.6-3): run it on a quiet machine; a failure under heavy load names the pair.
"""

from __future__ import annotations

import json

import pytest

from gcs.cli import main as gcs_main
from gcs.trials.config import load_trial
from gcs.trials.fast import run_fast
from gcs.trials.report import validate_results
from tests.trial_files import short_gust_trial, still_air_gust_trial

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


PAPER_CONTROLLERS = ["pi", "pi_do", "pi_eso", "adrc", "mrac", "imrac", "pi_adaptive"]
AGREE = 0.15
#: Controllers whose still-air RMS y is known to differ (xfail naming the pair instead of failing).
#: Empty: ADRC's fast-mode bimodality across host-timing draws (0.25-0.90 cm, found on branch h5 at
#: 760a093 / fae1d08) is gone on the rig of main since 692065a (h5 merged onto h1's current-time EKF2
#: estimate, the autotuned attitude loop, the observers' input model): 0.217 cm for host seeds 1-8,
#: and also with the paper's ESO (adrc_paper), so every row is held to 15 % again.
BIMODAL_STILL_AIR: set[str] = set()


@pytest.mark.e2e
def test_seven_paper_controllers_fast_equals_realtime(tmp_path, capsys):
    trial = tmp_path / "fast_vs_rt.toml"
    # still air scored from 14 s: by then the take-off transient of the adaptive laws (whose start
    # differs by some 0.1 s between the modes: connection, arming) has died out
    trial.write_text(still_air_gust_trial("fast_vs_rt", PAPER_CONTROLLERS, quiet_s=(14.0, 30.0), gust_s=(30.0, 34.0),
                                          duration_s=36.0))
    out = tmp_path / "rt"
    code = gcs_main(["trial", str(trial), "--realtime", "--jobs", "2", "--out", str(out), "--quiet", "--no-plots"])
    err = capsys.readouterr().err
    assert code == 0, err
    rt = {r["controller"]: r for r in json.loads((out / "results.json").read_text())["runs"]}
    cfg = load_trial(trial)
    pairs, bad, unresolved = [], [], []
    for entry in cfg.entries:
        fast = run_fast(cfg, entry, 1)
        r = rt[entry.name]
        assert not fast.crashed and not r["crashed"], (entry.name, fast.crash_reason, r.get("crash_reason"))
        f_max, r_max = fast.metrics.max_cm[1], r["metrics"]["max_cm"][1]
        f_rms, r_rms = fast.metrics.extra["quiet_rms_cm_y"], r["extra"]["quiet_rms_cm_y"]
        pairs.append(f"{entry.name}: MaxAE_y {f_max:.2f}/{r_max:.2f} cm, still-air RMS y {f_rms:.3f}/{r_rms:.3f} cm "
                     "(fast/real time)")
        if abs(r_max - f_max) > AGREE * f_max:
            bad.append(pairs[-1])
        elif abs(r_rms - f_rms) > AGREE * f_rms:
            (unresolved if entry.name in BIMODAL_STILL_AIR else bad).append(pairs[-1])
    print("\n".join(pairs))
    assert not bad, "fast and real time differ by more than 15 %:\n" + "\n".join(bad) + "\nall:\n" + "\n".join(pairs)
    if unresolved:
        pytest.xfail("still-air RMS y of a bimodal loop differs by more than 15 % (see BIMODAL_STILL_AIR): "
                     + "; ".join(unresolved))
