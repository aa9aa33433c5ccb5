"""Benchmark: the canonical 80 s hover_wind trial for pi_eso in fast lock-step mode.

Everything a real flight does is included: the full sim (1 kHz physics, rotors, ESC lag, drag,
Dryden wind, onboard attitude control, mocap), MAVLink 2 encoding/decoding both ways through the
in-memory pipe with the 40 ms delay model, the ground station's link/session/controller, the
per-tick recording and the tlog. Not included: plots and tables.

    python bench/trial_speed.py [--controller pi_eso] [--profile]

The last line is ``trial_speed_x: <simulated seconds per wall second>`` (goal >= 200, issue 15; median of 3 runs);
the line before it, ``trial_speed_cpu_x``, is the same on the CPU time of the thread that runs the trial
(sim and station lock-step in it), which other jobs on the machine disturb less than the wall clock. Not
the whole process's CPU time: after the run's one matrix exponential (the ESO's discretization) an OpenBLAS
worker thread spins on the other core for ~0.1 s, which is not on the trial's path.
``--profile`` prints the top functions by cumulative and by own time (cProfile).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from gcs.trials.config import load_trial  # noqa: E402
from gcs.trials.fast import run_fast  # noqa: E402


ROOMS = (
    ("gcs/trials/", "trials (runner, recorder, metrics)"),
    ("gcs/control/", "gcs.control (controllers, setpoint)"),
    ("mc_pos_control", "gcs.control (controllers, setpoint)"),
    ("gcs/", "gcs link / station / session / tlog"),
    ("plant_sim/runtime", "plant_sim runtime / endpoint / commander / link"),
    ("plant_sim/mavlink_endpoint", "plant_sim runtime / endpoint / commander / link"),
    ("plant_sim/telemetry", "plant_sim runtime / endpoint / commander / link"),
    ("plant_sim/autopilot/commander", "plant_sim runtime / endpoint / commander / link"),
    ("plant_sim/autopilot/params_store", "plant_sim runtime / endpoint / commander / link"),
    ("plant_sim/link", "plant_sim runtime / endpoint / commander / link"),
    ("plant_sim/", "plant_sim physics (vehicle, wind, mocap, kernel)"),
    ("pymavlink", "pymavlink"),
)


def room_of(filename: str) -> str:
    for key, name in ROOMS:
        if key in filename:
            return name
    return "builtins / numpy / numba dispatch"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="pi_eso")
    parser.add_argument("--trial", default="hover_wind")
    parser.add_argument("--profile", action="store_true")
    args = parser.parse_args()

    cfg = load_trial(args.trial).select([args.controller])
    entry = cfg.entries[0]
    with tempfile.TemporaryDirectory() as tmp:
        # warm-up: numba kernels load from cache / compile, imports settle (not timed)
        t0 = time.perf_counter()
        run_fast(cfg.with_duration(2.0), entry, cfg.seed)
        warm = time.perf_counter() - t0
        print(f"warm-up (2 s trial incl. JIT load/compile): {warm:.2f} s")
        prof = cProfile.Profile() if args.profile else None
        t0 = time.perf_counter()
        c0 = time.thread_time()
        if prof:
            prof.enable()
        result = run_fast(cfg, entry, cfg.seed, tlog_path=str(Path(tmp) / "bench.tlog"))
        if prof:
            prof.disable()
        wall = time.perf_counter() - t0
        cpu = time.thread_time() - c0
    m = result.metrics
    print(f"{args.trial} / {args.controller}: sim {result.sim_s:.1f} s in {wall:.2f} s wall; crashed={result.crashed}; "
          f"MaxAE [{m.max_cm[0]:.2f} {m.max_cm[1]:.2f} {m.max_cm[2]:.2f}] cm")
    if prof:
        stats = pstats.Stats(prof)
        stats.sort_stats("tottime").print_stats(25)
        print("own time by room (cProfile, inflated by the profiler):")
        rooms: dict[str, float] = {}
        for (filename, _line, _fn), (_cc, _nc, tottime, _ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
            rooms[room_of(filename)] = rooms.get(room_of(filename), 0.0) + tottime
        total = sum(rooms.values()) or 1.0
        for name, secs in sorted(rooms.items(), key=lambda kv: -kv[1]):
            print(f"  {name:52s} {secs:6.2f} s  {100 * secs / total:5.1f} %")
    sim_total = float(result.extra.get("sim_total_s") or result.sim_s)   # the scored 80 s + the landing
    print(f"simulated {sim_total:.1f} s in total (take-off, 80 s hover, landing: {result.extra.get('landing')})")
    periods = float(result.extra.get("pose_steps", 0)) + float(result.extra.get("watchdog_steps", 0))
    if periods:
        print(f"per station period: {1e6 * wall / periods:.0f} us wall, {1e6 * cpu / periods:.0f} us CPU "
              f"({periods:.0f} periods)")
    print(f"trial_speed_cpu_x (simulated s per CPU s of the trial thread; less sensitive to other load): {sim_total / cpu:.1f}")
    print(f"trial_speed_x: {sim_total / wall:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
