"""Conformance with MAVProxy: it connects non-interactively to the sim's GCS link (real UDP), sees
the PX4 heartbeat and flight mode, and follows arming, a mode change and STATUSTEXT events that a
second client causes on the API link."""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from tests.test_sim_mavlink_udp import command, connect, start_serve, stop

# MAVProxy's script installed beside this interpreter (a venv's bin/ need not be on PATH), else on PATH
_BESIDE = Path(sys.executable).parent / "mavproxy.py"
MAVPROXY = str(_BESIDE) if _BESIDE.is_file() else shutil.which("mavproxy.py")


class LineReader:
    """Collects a subprocess's stdout lines on a thread; ``wait_for(text)`` scans them."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._queue: queue.Queue[str] = queue.Queue()
        self._thread = threading.Thread(target=self._pump, args=(proc,), daemon=True)
        self._thread.start()

    def _pump(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            self._queue.put(line.rstrip("\n"))

    def wait_for(self, text: str, timeout_s: float = 15.0) -> str | None:
        end = time.monotonic() + timeout_s
        for line in self.lines:
            if text in line:
                return line
        while time.monotonic() < end:
            try:
                line = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            self.lines.append(line)
            if text in line:
                return line
        return None


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy (mavproxy.py) is not installed")
def test_mavproxy_sees_heartbeat_mode_and_arming(udp_ports, tmp_path):
    api, api_remote, gcs, gcs_remote = udp_ports(4)
    sim, _ = start_serve("--api-port", str(api), "--api-remote", str(api_remote), "--gcs-port", str(gcs),
                         "--gcs-remote", str(gcs_remote), "--duration", "120")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    mavproxy = subprocess.Popen(
        [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{gcs_remote}", "--daemon", "--non-interactive",
         "--default-modules=", f"--state-basedir={tmp_path}"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    reader = LineReader(mavproxy)
    client = None
    try:
        assert reader.wait_for("Detected vehicle 1:1"), reader.lines
        assert reader.wait_for("Mode MANUAL"), reader.lines
        client = connect(api_remote)
        assert client.wait_heartbeat(timeout=5) is not None
        assert command(client, 400, 1).result == 0  # arm
        assert reader.wait_for("ARMED"), reader.lines
        assert command(client, 176, 1 | 128, 4, 3).result == 0  # AUTO.LOITER (Hold)
        assert reader.wait_for("Mode LOITER"), reader.lines
        assert reader.wait_for("AP: Mode: Hold"), reader.lines  # the STATUSTEXT reached MAVProxy too
        assert command(client, 400, 0).result == 0  # disarm on the ground
        assert reader.wait_for("DISARMED"), reader.lines
    finally:
        if client is not None:
            client.close()
        mavproxy.terminate()
        try:
            mavproxy.wait(timeout=10)
        except subprocess.TimeoutExpired:
            mavproxy.kill()
            mavproxy.wait()
        code, _ = stop(sim)
    assert code == 0
