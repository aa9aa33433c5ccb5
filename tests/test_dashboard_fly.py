"""`gcs fly --sim` opens the dashboard on a real terminal (a pseudo-terminal here), shows the live
link to the bundled vehicle, and `q` quits cleanly: exit code 0, the sim child process gone.

This is the wiring test of gcs.fly → gcs.dashboard.app.run_dashboard(runner, ...) with the real
terminal driver; the key-by-key flight is in test_dashboard_live.py.
"""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import struct
import sys
import termios
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[1]
_ESCAPES = re.compile(rb"\x1b\[[0-9;?<>=]*[a-zA-Z]|\x1b[()][0-9A-Za-z]|\x1b[=>]")


class PtyProcess:
    """A child process on a fresh pseudo-terminal of ``cols`` x ``rows``."""

    def __init__(self, argv: list[str], cols: int = 120, rows: int = 40) -> None:
        self.pid, self.master = pty.fork()
        if self.pid == 0:  # child
            os.chdir(ROOT)
            os.execv(argv[0], argv)
        fcntl.ioctl(self.master, termios.TIOCSWINSZ, struct.pack("HHHH", rows, cols, 0, 0))
        self.output = b""
        self.exit_code: int | None = None

    def text(self) -> str:
        """Everything written so far, escape sequences removed."""
        return _ESCAPES.sub(b"", self.output).decode("utf-8", errors="replace")

    def read_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.exit_code is None:
            ready, _, _ = select.select([self.master], [], [], 0.05)
            if ready:
                try:
                    data = os.read(self.master, 65536)
                except OSError:
                    data = b""
                self.output += data
            self.poll()

    def wait_for_text(self, needle: str, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and self.exit_code is None:
            self.read_for(0.2)
            if needle in self.text():
                return True
        return needle in self.text()

    def poll(self) -> int | None:
        if self.exit_code is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.exit_code = os.waitstatus_to_exitcode(status)
        return self.exit_code

    def press(self, key: bytes) -> None:
        os.write(self.master, key)

    def kill(self) -> None:
        if self.poll() is None:
            os.kill(self.pid, 9)
            os.waitpid(self.pid, 0)
        os.close(self.master)


def test_gcs_fly_sim_opens_the_dashboard_and_q_quits(udp_ports, tmp_path):
    (connect_port, api_port, gcs_port, gcs_remote, control_port) = udp_ports(5)
    tlog = tmp_path / "fly.tlog"
    argv = [sys.executable, "-m", "gcs.cli", "fly", "--sim", "--connect",
            f"udpin:127.0.0.1:{connect_port}", "--sim-api-port", str(api_port),
            "--sim-gcs-port", str(gcs_port), "--sim-gcs-remote", str(gcs_remote),
            "--sim-control-port", str(control_port), "--tlog", str(tlog)]
    proc = PtyProcess(argv)
    try:
        assert proc.wait_for_text("LINK OK", 30.0), proc.text()[-2000:]
        assert proc.wait_for_text("● REC", 5.0), proc.text()[-2000:]   # recording indicator
        proc.press(b"q")                                # disarmed: quits without a question
        proc.read_for(15.0) if proc.poll() is None else None
        assert proc.poll() == 0, proc.text()[-2000:]
    finally:
        proc.kill()
    assert tlog.stat().st_size > 0                     # the flight log was written
    # the bundled sim child is gone: its side-channel port can be bound again
    import socket
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", control_port))
