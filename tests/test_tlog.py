"""The .tlog writer: standard format read back by pymavlink, both directions, survives SIGKILL."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

from gcs.link.connection import GcsLink  # noqa: E402
from gcs.link.tlog import TIME_BASE_SIMULATED, TlogWriter, read_tlog  # noqa: E402
from plant_sim.link import LinkImpairment, MemoryPipe  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


class _Sink:
    frame = b""

    def write(self, b):
        self.frame = bytes(b)


def test_round_trip_both_directions_with_simulated_time(tmp_path):
    t = [0.0]
    clock = lambda: t[0]  # noqa: E731
    gcs_end, vehicle_end = MemoryPipe.pair(clock, LinkImpairment(), LinkImpairment())
    path = tmp_path / "flight.tlog"
    link = GcsLink(gcs_end, clock, tlog=TlogWriter(path, time_source=clock, time_base=TIME_BASE_SIMULATED))
    vehicle = mavlink.MAVLink(_Sink(), 1, 1)
    for i in range(20):
        t[0] = 0.5 * i
        vehicle.send(vehicle.local_position_ned_encode(i, float(i), 0, -1, 0, 0, 0))
        vehicle_end.send(vehicle.file.frame)
        link.poll()
        link.service()
        link.send_attitude_target((1, 0, 0, 0), 0.5)
    link.close()
    records = read_tlog(path)
    by_source = {}
    for ts, msg in records:
        by_source.setdefault(msg.get_srcSystem(), []).append((ts, msg))
    assert len(by_source[1]) == 20 and [m.x for _, m in by_source[1]] == [float(i) for i in range(20)]
    assert sum(1 for _, m in by_source[245] if m.get_type() == "SET_ATTITUDE_TARGET") == 20
    assert any(m.get_type() == "HEARTBEAT" for _, m in by_source[245])
    stamps = [ts for ts, _ in records]
    assert stamps == sorted(stamps) and abs(stamps[-1] - 9.5) < 1e-6  # simulated seconds, µs resolution
    meta = json.loads(Path(str(path) + ".json").read_text())
    assert meta["time_base"] == "simulated_us"
    # the raw layout: 8-byte big-endian µs then the frame, for the first record
    raw = path.read_bytes()
    assert int.from_bytes(raw[:8], "big") == 0 and raw[8] == 0xFD


def test_wall_clock_timestamps_by_default(tmp_path):
    path = tmp_path / "wall.tlog"
    before = time.time()
    with TlogWriter(path) as w:
        enc = mavlink.MAVLink(_Sink(), 245, 190)
        enc.send(enc.heartbeat_encode(6, 8, 0, 0, 4))
        w.write(enc.file.frame)
    (ts, msg), = read_tlog(path)
    assert before - 1 <= ts <= time.time() + 1 and msg.get_type() == "HEARTBEAT"
    # pymavlink's own reader (what MAVExplorer/mavlogdump use) also accepts it
    conn = mavutil.mavlink_connection(str(path))
    assert conn.recv_match(type="HEARTBEAT").get_srcSystem() == 245


def test_link_on_a_monotonic_clock_writes_wall_time_into_a_wall_tlog(tmp_path):
    """The station's link runs on time.monotonic in real time; a wall-time tlog must still carry Unix
    µs (it was dated 1970 from the monotonic clock, so it could not be lined up with MAVProxy's)."""
    gcs_end, vehicle_end = MemoryPipe.pair(time.monotonic, LinkImpairment(), LinkImpairment())
    path = tmp_path / "flight.tlog"
    link = GcsLink(gcs_end, time.monotonic, tlog=TlogWriter(path))
    vehicle = mavlink.MAVLink(_Sink(), 1, 1)
    before = time.time()
    for i in range(5):
        vehicle.send(vehicle.local_position_ned_encode(i, float(i), 0, -1, 0, 0, 0))
        vehicle_end.send(vehicle.file.frame)
        link.poll()
        link.service()
        link.send_attitude_target((1, 0, 0, 0), 0.5)
    link.close()
    records = read_tlog(path)
    assert {m.get_srcSystem() for _, m in records} == {1, 245}
    assert all(before - 1.0 <= ts <= time.time() + 1.0 for ts, _ in records)


WRITER = textwrap.dedent("""
    import os, sys, time
    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import common as mavlink
    from gcs.link.tlog import TlogWriter
    class Sink:
        frame = b""
        def write(self, b): self.frame = bytes(b)
    w = TlogWriter(sys.argv[1])
    enc = mavlink.MAVLink(Sink(), 245, 190)
    i = 0
    while True:
        enc.send(enc.local_position_ned_encode(i, float(i), 0.0, -1.0, 0.0, 0.0, 0.0))
        w.write(enc.file.frame)
        i += 1
        if i == 500:
            print("written", flush=True)
        time.sleep(0.0005)
""")


def test_sigkilled_writer_leaves_a_readable_log(tmp_path):
    path = tmp_path / "killed.tlog"
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], stdout=subprocess.PIPE, text=True,
                            cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        assert proc.stdout.readline().strip() == "written"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    records = read_tlog(path)
    xs = [m.x for _, m in records]
    assert len(xs) >= 500 and xs == [float(i) for i in range(len(xs))]  # nothing lost, nothing garbled


def test_batched_writer_writes_whole_records_on_flush(tmp_path):
    path = tmp_path / "batched.tlog"
    t = [1.0]
    w = TlogWriter(path, time_source=lambda: t[0], time_base=TIME_BASE_SIMULATED, batch=True)
    enc = mavlink.MAVLink(_Sink(), 245, 190)
    for i in range(3):
        enc.send(enc.heartbeat_encode(6, 8, 0, i, 4))
        w.write(enc.file.frame)
    assert path.stat().st_size == 0  # nothing written before the flush
    w.flush()
    assert [m.custom_mode for _, m in read_tlog(path)] == [0, 1, 2]
    enc.send(enc.heartbeat_encode(6, 8, 0, 3, 4))
    w.write(enc.file.frame)
    w.close()  # close flushes the rest
    assert len(read_tlog(path)) == 4
