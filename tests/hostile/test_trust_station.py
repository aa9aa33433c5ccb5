"""The station trusts only its vehicle (issue 13 item 2): it locks onto the first vehicle HEARTBEAT's
address and ids and sends only there; frames claiming that identity from another address are refused,
counted and shown; a second heartbeat source for the vehicle's sysid is a fault (event, summary, Hold).

The vehicle, the stranger and the spoofer are separate sockets on loopback (and, in the flight test,
separate processes: `gcs fly --sim --headless` plus a spoofer/stranger process)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as m  # noqa: E402

from gcs.link.connection import GcsLink  # noqa: E402
from gcs.link.transport import MavutilTransport  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONUNBUFFERED": "1"}


class Peer:
    """A UDP socket on loopback speaking MAVLink as (sysid, compid)."""

    def __init__(self, station_port: int, sysid: int, compid: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.dest = ("127.0.0.1", station_port)
        self.mav = m.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.received = 0

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.dest)

    def heartbeat(self, mav_type=m.MAV_TYPE_QUADROTOR, autopilot=m.MAV_AUTOPILOT_PX4) -> None:
        self.send(self.mav.heartbeat_encode(mav_type, autopilot, 129, 6 << 16, 4))

    def drain(self) -> int:
        while True:
            try:
                self.sock.recvfrom(65535)
                self.received += 1
            except BlockingIOError:
                return self.received

    def close(self) -> None:
        self.sock.close()


def _until(pred, timeout_s: float, step) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        step()
        if pred():
            return True
        time.sleep(0.005)
    return False


@pytest.fixture
def station(udp_ports):
    port, = udp_ports(1)
    link = GcsLink(MavutilTransport(f"udpin:127.0.0.1:{port}"), time.monotonic)
    yield link, port
    link.close()


def test_station_sends_only_to_its_vehicle_and_refuses_a_spoofer(station):
    link, port = station
    vehicle, stranger, spoofer = Peer(port, 1, 1), Peer(port, 77, 1), Peer(port, 1, 1)
    faults, events = [], []
    link.on_trust_fault.append(faults.append)
    link.on_trust_event.append(lambda sev, text: events.append((sev, text)))
    try:
        stranger.heartbeat(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID)  # heard first: must not become a peer
        link.poll()
        link.service()
        vehicle.heartbeat()
        assert _until(lambda: link.vehicle_locked, 2.0, link.poll)
        assert link.vehicle_addr == vehicle.sock.getsockname() and events[-1][1].startswith("locked onto vehicle 1/1")
        vehicle.send(vehicle.mav.local_position_ned_encode(10, 0.1, 0.2, -1.0, 0, 0, 0))
        assert _until(lambda: link.state.position_ned is not None, 2.0, link.poll)
        for _ in range(20):  # heartbeats, setpoints
            link.send_attitude_target((1.0, 0.0, 0.0, 0.0), 0.5)
            link.service(time.monotonic() + 2.0)
        assert _until(lambda: vehicle.drain() >= 20, 2.0, lambda: None)
        time.sleep(0.2)
        assert stranger.drain() == 0                                    # the stranger got nothing
        # a spoofer claiming 1/1 from another address: a false position, then a heartbeat
        spoofer.send(spoofer.mav.local_position_ned_encode(20, 3.0, 0.0, -1.0, 0, 0, 0))
        assert _until(lambda: link.stats.spoofed >= 1, 2.0, link.poll)
        assert link.state.position_ned[0] == pytest.approx(0.1)         # refused, not applied
        assert any(sev == 3 and "claiming vehicle 1" in text for sev, text in events)
        assert not faults
        spoofer.heartbeat()
        assert _until(lambda: bool(faults), 2.0, link.poll)
        assert "second heartbeat source for sysid 1" in faults[0] and link.trust_summary()["faults"] == faults
        assert link.trust_summary()["spoofed_frames"] == 2 and spoofer.drain() == 0
        vehicle.send(vehicle.mav.local_position_ned_encode(30, 0.15, 0.2, -1.0, 0, 0, 0))
        assert _until(lambda: link.state.position_ned[0] == pytest.approx(0.15), 2.0, link.poll)  # still its vehicle
    finally:
        for p in (vehicle, stranger, spoofer):
            p.close()


def test_a_second_heartbeat_source_makes_the_station_hold(udp_ports):
    """GroundStation: the fault is an event and the session goes to Hold (a recorded hold request)."""
    from gcs.station import GroundStation
    from gcs.control.vehicle_model import load_vehicle_model

    port, = udp_ports(1)
    st = GroundStation(MavutilTransport(f"udpin:127.0.0.1:{port}"), time.monotonic, "pi", load_vehicle_model("mk_quad"))
    holds = []
    st.session.hold = lambda: holds.append(True)   # the session's own Hold is tested elsewhere
    st.link.on_trust_fault[:] = [lambda text: st.session.hold()]
    vehicle, spoofer = Peer(port, 1, 1), Peer(port, 1, 1)
    try:
        vehicle.heartbeat()
        assert _until(lambda: st.link.vehicle_locked, 2.0, st.link.poll)
        spoofer.heartbeat()
        assert _until(lambda: bool(holds), 2.0, st.link.poll)
        assert any(e.severity == 2 and "second heartbeat source" in e.text for e in st.events)
    finally:
        vehicle.close()
        spoofer.close()
        st.close()


ATTACKER = r'''
import json, os, socket, sys, time
os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as m
port, truth, out = int(sys.argv[1]), sys.argv[2], sys.argv[3]
def airborne():
    try:
        lines = open(truth).read().splitlines()[-5:]
        rows = [json.loads(l) for l in lines if l.strip()]
        return any(-r["position_ned"][2] > 0.8 for r in rows if "position_ned" in r)
    except (OSError, ValueError, KeyError, IndexError):
        return False
end = time.monotonic() + 60
while not airborne() and time.monotonic() < end:
    time.sleep(0.05)
stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); stranger.bind(("127.0.0.1", 0)); stranger.setblocking(False)
spoof = socket.socket(socket.AF_INET, socket.SOCK_DGRAM); spoof.bind(("127.0.0.1", 0))
s77 = m.MAVLink(None, srcSystem=77, srcComponent=1); s1 = m.MAVLink(None, srcSystem=1, srcComponent=1)
stranger.sendto(s77.heartbeat_encode(6, 8, 0, 0, 4).pack(s77), ("127.0.0.1", port))
t0 = time.monotonic(); got = 0; k = 0
while time.monotonic() - t0 < 3.0:
    spoof.sendto(s1.heartbeat_encode(2, 12, 129, 6 << 16, 4).pack(s1), ("127.0.0.1", port))
    spoof.sendto(s1.local_position_ned_encode(k, 3.0, 0.0, -1.0, 0, 0, 0).pack(s1), ("127.0.0.1", port))
    k += 20
    try:
        while True:
            stranger.recvfrom(65535); got += 1
    except BlockingIOError:
        pass
    time.sleep(0.02)
open(out, "w").write(json.dumps({"stranger_received": got, "attacked": airborne() or k > 0}))
'''


@pytest.mark.e2e
def test_a_spoofer_process_during_a_flight_is_refused_loudly_and_the_vehicle_holds(tmp_path, udp_ports):
    connect, = udp_ports(1)
    truth, summary, report = tmp_path / "truth.jsonl", tmp_path / "s.json", tmp_path / "attack.json"
    fly = subprocess.Popen([sys.executable, "-m", "gcs.cli", "fly", "--sim", "--headless", "--controller", "pi_eso",
                            "--connect", f"udpin:127.0.0.1:{connect}", "--sim-gcs-port", "0", "--hover-s", "8",
                            "--summary-json", str(summary), "--timeout", "40", "--truth-log", str(truth)],
                           cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    attacker = subprocess.Popen([sys.executable, "-c", ATTACKER, str(connect), str(truth), str(report)],
                                cwd=REPO, env=ENV)
    try:
        out, _ = fly.communicate(timeout=180)
        attacker.wait(timeout=60)
    finally:
        for p in (fly, attacker):
            if p.poll() is None:
                p.kill()
    doc = json.loads(summary.read_text())
    attack = json.loads(report.read_text())
    assert fly.returncode == 1, out[-2000:]                                    # the flight is reported failed
    assert attack["stranger_received"] == 0                                  # nothing leaked to the stranger
    trust = doc["link_trust"]
    assert trust["faults"] and "second heartbeat source for sysid 1" in trust["faults"][0]
    assert trust["spoofed_frames"] >= 2                                      # heartbeat + false position
    assert any("link trust" in p for p in doc["problems"])
    # the false 3 m position never reached the controller: the vehicle stayed near its hover point
    rows = [json.loads(line) for line in truth.read_text().splitlines() if line.strip()]
    xs = [r["position_ned"][0] for r in rows if "position_ned" in r]
    assert len(xs) > 100 and max(abs(x) for x in xs) < 0.3
