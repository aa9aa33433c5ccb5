"""Fast mode's timing: the measurement-synchronous loop on simulated time.

- the station steps on each pose arrival: its start phase against the sim's telemetry grid does not
  change a single number, and the position age at each step is the host timing alone;
- every telemetry phase across the period (worst as well as best) gives the same position age at the
  steps, and (once the sim's estimate is current-time) flies still air without a limit cycle;
- the host-timing model and the pose detector on raw datagrams.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.trials.config import load_trial
from gcs.trials.fast import HOST_NET_MS, HOST_PROC_MS, HostTiming, carries_pose, run_fast
from tests.trial_files import still_air_gust_trial

STILL = still_air_gust_trial("still", ["pi_eso", "pi"], quiet_s=(6.0, 12.0), gust_s=(30.0, 31.0), duration_s=12.0)
PERIOD_S = 0.02


@pytest.fixture(scope="module")
def still(tmp_path_factory):
    path = tmp_path_factory.mktemp("timing") / "still.toml"
    path.write_text(STILL)
    return load_trial(path)


@pytest.mark.parametrize("name", ["pi_eso", "pi"])
def test_station_start_phase_changes_nothing(still, name):
    entry = next(e for e in still.entries if e.name == name)
    runs = [run_fast(still, entry, 1, station_start_s=s) for s in (0.001, 0.006, 0.0113, 0.0171)]
    ref = runs[0]
    for r in runs:
        assert not r.crashed, r.crash_reason
        assert r.metrics.rms_cm == pytest.approx(ref.metrics.rms_cm, rel=1e-6)
        assert r.extra["pose_age_p50_ms"] == pytest.approx(ref.extra["pose_age_p50_ms"])
        assert r.extra["watchdog_steps"] <= 2           # only before the first pose arrives


def _phase_runs(still):
    entry = next(e for e in still.entries if e.name == "pi_eso")
    return [(float(p), run_fast(still, entry, 1, stream_phase_s=float(p))) for p in np.arange(0.0, PERIOD_S, 0.004)]


@pytest.fixture(scope="module")
def phase_runs(still):
    return _phase_runs(still)


def test_every_telemetry_phase_gives_the_same_position_age(phase_runs, still):
    """The sim's telemetry grid shifted across the whole period: the station follows the arrivals,
    so the age of the pose at each control step is the host timing alone, at every phase.

    With an ideal host (no timing draws) the age is the same to the microsecond at every phase; with
    the measured host timing each phase's median age is the timing model's median within the
    sampling error of ~600 steps (the draws are keyed by the arrival instants, so phases draw
    different samples of the same distribution)."""
    entry = next(e for e in still.entries if e.name == "pi_eso")
    ideal = [run_fast(still, entry, 1, stream_phase_s=float(p), host_timing=HostTiming(1, scale=0.0))
             .extra["pose_age_p50_ms"] for p in (0.0, 0.007, 0.013)]
    assert max(ideal) - min(ideal) < 1e-3 and max(ideal) < 0.05, ideal       # ms
    model = HostTiming(1)
    model_p50 = float(np.median([model.draw() for _ in range(20000)])) * 1e3
    ages = [r.extra["pose_age_p50_ms"] for _, r in phase_runs]
    assert all(abs(a - model_p50) < 0.1 for a in ages), (model_p50, ages)
    assert max(ages) < 1.5, ages                                              # ms: host timing only
    for phase, r in phase_runs:
        assert r.extra["watchdog_steps"] <= 2, (phase, r.extra)


def test_every_telemetry_phase_flies_still_air_without_a_limit_cycle(phase_runs):
    rms_y = []
    for phase, r in phase_runs:
        assert not r.crashed, (phase, r.crash_reason)
        assert max(r.metrics.rms_cm) < 0.5, (phase, r.metrics.rms_cm)        # still air: no limit cycle
        rms_y.append(r.metrics.rms_cm[1])
    assert max(rms_y) < 1.3 * min(rms_y), rms_y                               # the same within 30 %


def test_host_timing_follows_the_measured_quantiles():
    h = HostTiming(3)
    draws = np.array([h.draw() for _ in range(20000)]) * 1e3
    lo = HOST_NET_MS[0] + HOST_PROC_MS[0]
    hi = HOST_NET_MS[-1] + HOST_PROC_MS[-1]
    assert lo <= draws.min() and draws.max() <= hi
    assert HOST_NET_MS[2] + HOST_PROC_MS[1] < np.median(draws) < HOST_NET_MS[3] + HOST_PROC_MS[3]
    again = HostTiming(3)
    assert [again.draw() for _ in range(5)] == pytest.approx(list(draws[:5] / 1e3))   # seeded
    assert HostTiming(3).draw(0.125) == HostTiming(3).draw(0.125) != HostTiming(3).draw(0.145)   # keyed
    assert HostTiming(3, scale=0.0).draw() == 0.0
    # keyed by the event's time: the same event, the same draw, whatever came before it
    keyed = np.array([h.draw(0.02 * k + 0.0031) for k in range(20000)]) * 1e3
    assert lo <= keyed.min() and keyed.max() <= hi
    assert HOST_NET_MS[2] + HOST_PROC_MS[1] < np.median(keyed) < HOST_NET_MS[3] + HOST_PROC_MS[3]
    assert HostTiming(3).draw(1.2345) == h.draw(1.2345) != h.draw(1.2346)


def test_pose_detector_walks_mavlink_datagrams():
    import os

    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common as mavlink

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav)
    lpn = mav.local_position_ned_encode(1234, 0.1, 0.2, -1.0, 0.0, 0.0, 0.0).pack(mav)
    att = mav.attitude_quaternion_encode(1234, 1, 0, 0, 0, 0, 0, 0).pack(mav)
    assert carries_pose(hb + att + lpn) and carries_pose(lpn)
    assert not carries_pose(hb + att) and not carries_pose(b"") and not carries_pose(b"\xfd\x05")
