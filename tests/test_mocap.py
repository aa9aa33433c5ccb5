"""Motion capture in: the mocap URL, Motive's frames → NED (PX4's external-vision guide), the sim's
NatNet server read by the ``natnet`` client library over loopback, and external vision accepted by
the sim's MAVLink endpoint."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from gcs.mocap import mocap_to_ned, parse_mocap_url
from plant_sim.natnet import NatNetServer, encode_frame, ned_to_mocap
from plant_sim.state import MocapSample


def test_mocap_url_parses_host_port_body_and_up():
    u = parse_mocap_url("natnet://10.0.0.5:1511?body=quad1&up=z")
    assert (u.host, u.port, u.body, u.up) == ("10.0.0.5", 1511, "quad1", "z")
    u = parse_mocap_url("natnet://127.0.0.1")
    assert (u.port, u.body, u.up) == (1510, None, "y")
    for bad in ("vrpn://x", "natnet://", "natnet://h?bodx=1", "natnet://h?up=x", "natnet://h:99999"):
        with pytest.raises(ValueError):
            parse_mocap_url(bad)


@pytest.mark.parametrize("up", ["y", "z"])
def test_frames_round_trip_and_follow_px4s_optitrack_convention(up):
    rng = np.random.default_rng(1)
    for _ in range(20):
        p = rng.normal(size=3)
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        pos_m, quat_m = ned_to_mocap(p, q, up)
        p2, q2 = mocap_to_ned(pos_m, quat_m, up)
        assert np.allclose(p2, p) and np.allclose(q2, q)
    # PX4's guide, Y-up: x = x_m, y = z_m, z = −y_m; q = (qw, qx, qz, −qy)
    pos, q = mocap_to_ned((1.0, 2.0, 3.0), (0.1, 0.2, 0.3, 0.9), "y")
    assert pos == (1.0, 3.0, -2.0) and q == (0.9, 0.1, 0.3, -0.2)
    # 1 m up in Motive (y) is −1 m in z (down) in NED
    assert mocap_to_ned((0, 1, 0), (0, 0, 0, 1), "y")[0][2] == -1.0
    assert mocap_to_ned((0, 0, 1), (0, 0, 0, 1), "z")[0][2] == -1.0


def test_frame_encoding_decodes_with_the_natnet_library():
    natnet = pytest.importorskip("natnet")
    from natnet.packet_buffer import PacketBuffer

    data = encode_frame(42, [(7, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0), True)], 12.5, stamp_us=12_500_000)
    buf = PacketBuffer(data)
    assert buf.read_uint16() == 7 and buf.read_uint16() == len(data) - 4
    frame = natnet.DataFrame.read_from_buffer(buf, natnet.Version(3, 1))
    assert buf.pointer == len(data)
    assert frame.prefix.frame_number == 42
    (rb,) = frame.rigid_bodies
    assert rb.id_num == 7 and rb.pos == (1.0, 2.0, 3.0) and rb.tracking_valid
    assert frame.suffix.timestamp == 12.5 and frame.suffix.stamp_transmit == 12_500_000


def test_natnet_source_reads_the_sims_stream_over_loopback():
    pytest.importorskip("natnet")
    from gcs.mocap.natnet import NatNetSource

    server = NatNetServer(0, body_name="quad", body_id=3)
    stop = threading.Event()
    q = np.array([math.cos(0.4), 0.0, 0.0, math.sin(0.4)])   # yaw 0.8 rad

    def serve() -> None:
        k = 0
        while not stop.is_set():
            server.poll()
            server.publish([MocapSample(t=0.02 * k, position_ned=np.array([1.0, -2.0, -1.5]), q_wxyz=q,
                                        t_available=0.02 * k)])
            k += 1
            time.sleep(0.02)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    source = None
    try:
        source = NatNetSource(f"natnet://127.0.0.1:{server.port}?body=quad", time.monotonic)
        deadline = time.monotonic() + 5.0
        poses = []
        while time.monotonic() < deadline and len(poses) < 5:
            poses += source.poll()
            time.sleep(0.05)
        assert len(poses) >= 5, f"no poses ({source.frames} frames, bodies {source.bodies})"
        assert source.bodies == {"quad": 3}
        last = poses[-1]
        assert np.allclose(last.position_ned, (1.0, -2.0, -1.5), atol=1e-6)
        assert np.allclose(last.q_wxyz, q, atol=1e-6)
        assert [p.t for p in poses] == sorted(p.t for p in poses)
        server.enabled = False          # a dropout: no frames leave
        time.sleep(0.15)
        source.poll()
        time.sleep(0.15)
        assert source.poll() == []
    finally:
        stop.set()
        thread.join(2.0)
        if source is not None:
            source.close()
        server.close()


def test_sim_endpoint_accepts_external_vision_as_ekf2_does():
    import os

    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common as mavlink

    from plant_sim.link import MemoryPipe
    from plant_sim.params import load_vehicle
    from plant_sim.runtime import SimRuntime
    from plant_sim.vehicle import SimVehicle

    vehicle = SimVehicle(load_vehicle("mk_quad"), seed=0)
    gcs_end, vehicle_end = MemoryPipe.pair(lambda: float(vehicle.t))
    runtime = SimRuntime.build(vehicle, {"api": vehicle_end})
    mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
    nan = math.nan
    gcs_end.send(mav.odometry_encode(1000, mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD, 0.1, 0.2, -0.3,
                                     [1, 0, 0, 0], nan, nan, nan, nan, nan, nan, [nan] + [0.0] * 20,
                                     [nan] + [0.0] * 20, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP).pack(mav))
    gcs_end.send(mav.odometry_encode(1000, mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_FRAME_BODY_FRD, 0, 0, 0,
                                     [1, 0, 0, 0], nan, nan, nan, nan, nan, nan, [nan] * 21, [nan] * 21).pack(mav))
    gcs_end.send(mav.vision_position_estimate_encode(2000, 0.1, 0.2, -0.3, 0.0, 0.0, 0.5).pack(mav))
    runtime.run_until(0.1)
    ev = runtime.endpoint.external_vision
    assert (ev["odometry"], ev["vision_position_estimate"], ev["rejected_frame"]) == (1, 1, 1)
    assert ev["last_position_ned"] == pytest.approx([0.1, 0.2, -0.3])
    w, x, y, z = ev["last_q_wxyz"]
    assert 2 * math.atan2(z, w) == pytest.approx(0.5)
    runtime.close()
