"""MemoryPipe / LinkImpairment: delay, jitter (FIFO), loss, seeding, next_due."""

from __future__ import annotations

import pytest

from plant_sim.link import LinkImpairment, MemoryPipe


class FakeClock:
    """A simulated clock we advance by hand (this *is* the real clock type of fast mode)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_default_rig_delays_uplink_40ms_and_not_downlink():
    clock = FakeClock()
    gcs, veh = MemoryPipe.pair(clock)
    gcs.send(b"up")
    veh.send(b"down")
    assert gcs.recv() == [b"down"]
    assert veh.recv() == []
    assert veh.next_due() == pytest.approx(0.040)
    clock.t = 0.0399
    assert veh.recv() == []
    clock.t = 0.040
    assert veh.recv() == [b"up"]
    assert veh.next_due() is None


def test_jitter_keeps_fifo_order_and_bounds():
    clock = FakeClock()
    gcs, veh = MemoryPipe.pair(clock, LinkImpairment(delay_s=0.01, jitter_s=0.05, seed=3), LinkImpairment())
    for i in range(200):
        clock.t = i * 0.001
        gcs.send(i.to_bytes(2, "big"))
    clock.t = 10.0
    got = [int.from_bytes(b, "big") for b in veh.recv()]
    assert got == list(range(200))


def test_jitter_spreads_arrivals():
    clock = FakeClock()
    pipe = MemoryPipe.create(clock, LinkImpairment(delay_s=0.0, jitter_s=0.02, seed=1), LinkImpairment())
    arrivals = []
    for i in range(50):
        clock.t = i * 1.0
        pipe.gcs_end.send(b"x")
        arrivals.append(pipe.vehicle_end.next_due() - clock.t)
        clock.t += 0.5
        pipe.vehicle_end.recv()
    assert min(arrivals) >= 0.0 and max(arrivals) <= 0.02
    assert max(arrivals) - min(arrivals) > 0.01


def test_loss_is_seeded_and_close_to_rate():
    def run(seed):
        clock = FakeClock()
        gcs, veh = MemoryPipe.pair(clock, LinkImpairment(loss=0.3, seed=seed), LinkImpairment())
        for i in range(2000):
            gcs.send(i.to_bytes(2, "big"))
        return veh.recv()
    a, b, c = run(7), run(7), run(8)
    assert a == b
    assert a != c
    assert 1200 < len(a) < 1600


def test_bad_impairment_rejected_and_close():
    with pytest.raises(ValueError):
        LinkImpairment(delay_s=-1)
    with pytest.raises(ValueError):
        LinkImpairment(loss=1.5)
    with pytest.raises(ValueError):
        LinkImpairment(jitter_s=float("nan"))
    clock = FakeClock()
    gcs, veh = MemoryPipe.pair(clock, LinkImpairment(), LinkImpairment())
    veh.close()
    gcs.send(b"x")
    assert veh.recv() == []


def test_impaired_udp_transport_delays_and_keeps_order(udp_ports):
    import socket
    import time

    from plant_sim.link import ImpairedTransport
    from plant_sim.udp import UdpTransport

    bind, remote = udp_ports(2)
    clock = FakeClock()
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", remote))
    peer.settimeout(2.0)
    udp = UdpTransport(bind, remote, bind_host="127.0.0.1")
    link = ImpairedTransport(udp, clock, incoming=LinkImpairment(delay_s=0.040), outgoing=LinkImpairment(delay_s=0.010))
    try:
        for i in range(5):
            peer.sendto(bytes([i]), ("127.0.0.1", bind))
        got: list[bytes] = []
        deadline = time.monotonic() + 2.0
        while udp.counters["datagrams_in"] < 5 and time.monotonic() < deadline:  # wait for the kernel
            got += link.recv()
        assert udp.counters["datagrams_in"] == 5
        assert got == []  # arrived on the socket, but not due before 40 ms of (simulated) time
        assert link.next_due() == pytest.approx(0.040)
        clock.t = 0.040
        assert link.recv() == [bytes([i]) for i in range(5)]
        link.send(b"out")
        assert link.next_due() == pytest.approx(0.050)
        clock.t = 0.050
        link.recv()  # pumps the outgoing queue
        assert peer.recvfrom(100)[0] == b"out"
    finally:
        link.close()
        peer.close()
