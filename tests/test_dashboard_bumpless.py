"""`gcs fly --sim`'s dashboard in still air, judged from the sim's truth log (issue 9, "Done when").

The flight is bench/dashboard_still_air.py's (one implementation): `plant-sim serve` with
``--truth-log`` and no wind file, a real-time GroundStation (RealtimeRunner) started right after the
sim's ready line, the Textual DashboardApp driven by Pilot with the controllers `gcs fly` gives it.
``a``, ``t``; 3 s after HOVER, 8 s of still-air hover: true RMS < 1 cm in every axis; then ``c``
every 3 s through every controller the dashboard offers, back to the first: tilt < 10° and
|position − hover point| < 10 cm throughout; ``l``: tilt < 10° through the landing, ending
landed and disarmed. About 75 s of real time; real-time figures move with the machine's load.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("plant_sim.serve", reason="plant-sim serve not landed yet")

pytestmark = pytest.mark.e2e

BENCH = Path(__file__).resolve().parents[1] / "bench" / "dashboard_still_air.py"
RMS_MAX_CM = 1.0
TILT_MAX_DEG = 10.0
POS_ERR_MAX_CM = 10.0


def _bench():
    spec = importlib.util.spec_from_file_location("dashboard_still_air", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # its dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


async def test_dashboard_still_air_and_bumpless_cycle(tmp_path):
    bench = _bench()
    fl = await bench.fly_dashboard(tmp_path, controller="pi_eso", hover_s=8.0, settle_s=3.0, dwell_s=3.0,
                                   log=lambda *a: None)
    lines: list[str] = []
    figures = bench.report(fl, print_=lines.append)
    text = "\n".join(lines) + f"\n(load average at start {fl.load[0]:.2f})"
    print(text)

    # every controller the dashboard offers, once, ending back on the first
    names = [s["controller"] for s in figures["switches"]]
    offered = list(fl.controllers)
    assert sorted(names) == sorted(offered) and names[-1] == "pi_eso", (names, offered)
    assert all(s["samples"] >= 100 for s in figures["switches"]), text   # ≈ 3 s of 50 Hz truth each

    assert max(figures["rms_cm"]) < RMS_MAX_CM, "still-air hover RMS:\n" + text
    bad = [s for s in figures["switches"]
           if not (s["max_tilt_deg"] < TILT_MAX_DEG and s["max_pos_err_cm"] < POS_ERR_MAX_CM)]
    assert not bad, "switches that were not bumpless:\n" + text
    assert figures["landing_max_tilt_deg"] < TILT_MAX_DEG, text
    assert fl.landed and fl.disarmed, text
