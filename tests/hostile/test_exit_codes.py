"""Finding: contract breaches — a traceback and exit 1, or a hang, instead of exit 2 with a message
naming the argument (or file) and the reason.

Each case runs the console entry point as a separate process and asserts exit 2, a message naming
the flag, and no traceback, within a few seconds (`--timeout nan` used to wait for ever).
As root a chmod'ed folder is still writable, so the unwritable location is /sys (refuses everyone).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONPATH=str(ROOT))
UNWRITABLE = "/sys/gcs-hostile-test.out"

FLY = [
    (["--sysid", "0"], "--sysid"), (["--sysid", "255"], "--sysid"), (["--sysid", "300"], "--sysid"),
    (["--compid", "0"], "--compid"),
    (["--tlog", UNWRITABLE], "--tlog"), (["--summary-json", UNWRITABLE], "--summary-json"),
    (["--tlog", "/proc/version/x.tlog"], "--tlog"), (["--summary-json", "/tmp"], "--summary-json"),
    (["--timeout", "nan"], "--timeout"), (["--timeout", "inf"], "--timeout"), (["--timeout", "-1"], "--timeout"),
    (["--hover-alt", "nan"], "--hover-alt"), (["--hover-s", "inf"], "--hover-s"), (["--hover-s", "-1"], "--hover-s"),
    (["--max-hover-error", "nan"], "--max-hover-error"), (["--max-oscillation", "-1"], "--max-oscillation"),
    (["--settle-s", "inf"], "--settle-s"), (["--loop-start-delay-ms", "nan"], "--loop-start-delay-ms"),
    (["--sim", "--sim-api-port", "70000"], "--sim-api-port"), (["--sim", "--sim-gcs-remote", "-1"], "--sim-gcs-remote"),
    (["--sim", "--truth-log", UNWRITABLE], "--truth-log"),
]
SERVE = [
    (["--duration", "inf"], "--duration"), (["--duration", "nan"], "--duration"), (["--duration", "-1"], "--duration"),
    (["--uplink-delay-ms", "nan"], "--uplink-delay-ms"), (["--jitter-ms", "-1"], "--jitter-ms"),
    (["--loss", "nan"], "--loss"), (["--rate-hz", "inf"], "--rate-hz"), (["--seed", "-1"], "--seed"),
    (["--sysid", "0"], "--sysid"), (["--truth-log", UNWRITABLE], "--truth-log"),
    (["--remote-host", "999.1.1.1"], "--remote-host"), (["--api-port", "0"], "--api-port"),
]


def _run(argv: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=ENV, cwd=ROOT, timeout=60)


def _assert_bad_input(r: subprocess.CompletedProcess, flag: str) -> None:
    out = r.stdout + r.stderr
    assert r.returncode == 2, out
    assert flag in out, out
    assert "Traceback" not in out, out


@pytest.mark.parametrize("args,flag", FLY, ids=[" ".join(a) for a, _ in FLY])
def test_gcs_fly_bad_argument_exits_2_naming_it(args, flag):
    _assert_bad_input(_run(["-m", "gcs.cli", "fly", "--headless", *args]), flag)


@pytest.mark.parametrize("args,flag", SERVE, ids=[" ".join(a) for a, _ in SERVE])
def test_plant_sim_serve_bad_argument_exits_2_naming_it(args, flag):
    _assert_bad_input(_run(["-m", "plant_sim.cli", "serve", *args]), flag)


def test_gcs_fly_sim_arg_the_sim_refuses_is_bad_input():
    r = _run(["-m", "gcs.cli", "fly", "--headless", "--sim", "--connect", "udpin:127.0.0.1:47919",
              "--sim-arg=--seed=-1", "--timeout", "20"])
    _assert_bad_input(r, "--seed")
