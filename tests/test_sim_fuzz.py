"""Hostile input: garbage, truncated and mutated frames, valid-CRC frames with random payloads
(NaN/inf floats, absurd ids), wrong targets and floods never crash the sim or corrupt its state,
and afterwards it still answers."""

from __future__ import annotations

import math
import re
import struct

import numpy as np
from fastcrc.crc16 import mcrf4xx

from plant_sim.autopilot.commander import FlightMode
from plant_sim.mavlink_endpoint import FrameParser
from plant_sim.telemetry import mavlink as m
from tests.test_sim_mavlink import SimRig

HANDLED = [m.MAVLINK_MSG_ID_HEARTBEAT, m.MAVLINK_MSG_ID_SET_MODE, m.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
           m.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, m.MAVLINK_MSG_ID_PARAM_SET, m.MAVLINK_MSG_ID_PING,
           m.MAVLINK_MSG_ID_TIMESYNC, m.MAVLINK_MSG_ID_COMMAND_INT, m.MAVLINK_MSG_ID_COMMAND_LONG,
           m.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET, m.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED]


def valid_crc_frame(rng: np.random.Generator, msgid: int, payload: bytes, sysid: int = 245, compid: int = 190,
                    seq: int = 0) -> bytes:
    """A MAVLink 2 frame with a correct CRC around an arbitrary payload."""
    cls = m.mavlink_map[msgid]
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16)
    crc = mcrf4xx(bytes([cls.crc_extra]), mcrf4xx(header[1:] + payload))
    return header + payload + struct.pack("<H", crc)


def target_offsets(msgid: int) -> list[int]:
    """Byte offsets of target_system / target_component in the wire payload of ``msgid``."""
    cls = m.mavlink_map[msgid]
    tokens = re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format.lstrip("<"))
    # one token per wire field (arrays are "4f", strings "16s")
    offsets, pos = [], 0
    for name, (count, code) in zip(cls.ordered_fieldnames, tokens):
        if name in ("target_system", "target_component"):
            offsets.append(pos)
        pos += struct.calcsize("<" + (count or "") + code)
    return offsets


def random_payload(rng: np.random.Generator, msgid: int) -> bytes:
    """Random bytes, sometimes with special floats planted, of a random (often truncated) length."""
    size = m.mavlink_map[msgid].unpacker.size
    data = bytearray(rng.integers(0, 256, size, dtype=np.uint8).tobytes())
    specials = [math.nan, math.inf, -math.inf, 1e38, -1e38, 0.0, 1.0, 21196.0]
    for _ in range(int(rng.integers(0, 4))):
        offset = int(rng.integers(0, max(size - 4, 1)))
        data[offset:offset + 4] = struct.pack("<f", specials[int(rng.integers(0, len(specials)))])
    if rng.random() < 0.6:  # aim at the vehicle, so the handlers run (not just the target check)
        for offset in target_offsets(msgid):
            data[offset] = 1 if rng.random() < 0.8 else 0
    cut = size if rng.random() < 0.5 else int(rng.integers(1, size + 1))
    return bytes(data[:cut])


def test_parser_survives_random_and_mutated_datagrams():
    rng = np.random.default_rng(3)
    parser = FrameParser()
    good = SimRig().mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(m.MAVLink(None, 245, 190))
    for _ in range(3000):
        kind = rng.integers(0, 4)
        if kind == 0:  # pure garbage
            data = rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes()
        elif kind == 1:  # a valid frame with flipped bytes
            data = bytearray(good)
            for _ in range(int(rng.integers(1, 4))):
                data[int(rng.integers(0, len(data)))] = int(rng.integers(0, 256))
            data = bytes(data)
        elif kind == 2:  # truncated
            data = good[: int(rng.integers(1, len(good)))]
        else:  # magic bytes with absurd lengths/ids, then a good frame
            data = bytes([0xFD, 255, 0, 0, 0, 1, 1, 0xFF, 0xFF, 0xFF]) + b"\xfe\x05" + good
        frames = parser.parse(data)
        for frame in frames:
            assert frame.msgid in m.mavlink_map
    c = parser.counters
    assert c["datagrams"] == 3000
    assert c["bad_crc"] > 100 and c["truncated"] > 100 and c["garbage_bytes"] > 1000
    assert parser.parse(good)[0].msg.command == 400  # still parses good input


def test_sim_survives_thousands_of_hostile_frames_and_still_answers():
    rng = np.random.default_rng(11)
    rig = SimRig()
    rig.run(0.3)
    params_before = dict(rig.rt.commander.params.as_dict())
    sent = 0
    for tick in range(150):
        batch = []
        for _ in range(40):
            msgid = HANDLED[int(rng.integers(0, len(HANDLED)))]
            payload = random_payload(rng, msgid)
            frame = valid_crc_frame(rng, msgid, payload, seq=sent & 0xFF)
            if rng.random() < 0.2:
                frame = frame[: int(rng.integers(1, len(frame)))]
            batch.append(frame)
            sent += 1
        if tick % 10 == 0:
            batch.append(rng.integers(0, 256, 2000, dtype=np.uint8).tobytes())
        rig.send_raw(b"".join(batch[:20]))
        rig.send_raw(b"".join(batch[20:]))
        rig.tick()
    # a flood of setpoints aimed at the vehicle with NaN / inf / huge quaternions
    for i in range(2000):
        q = [[math.nan, 0, 0, 0], [1e30, 0, 0, 0], [0, 0, 0, 0], [math.inf, 1, 1, 1]][i % 4]
        rig.send(rig.mav.set_attitude_target_encode(0, 1, 1, 7, q, 0, 0, 0, [math.nan, 2.0, -1.0, 0.5][i % 4]))
    rig.tick()
    stats = rig.rt.endpoint.stats()
    assert sent >= 6000
    assert stats["frames"] > 3000
    assert stats["rejected_setpoints"] >= 2000
    assert stats["handler_errors"] == 0  # nothing escaped the validation into an exception
    # the state is intact: finite physics, a real mode, parameters within their declared ranges
    state = rig.vehicle.state
    assert np.all(np.isfinite(state.position_ned)) and np.all(np.isfinite(state.q_wxyz))
    assert isinstance(rig.rt.commander.mode, FlightMode)
    store = rig.rt.commander.params
    for name, value in store.as_dict().items():
        spec = store.spec(name)
        assert spec.min <= value <= spec.max and math.isfinite(value), name
    assert store.as_dict().keys() == params_before.keys()
    # ... and it still answers: a disarm (forced, in case the fuzz armed it) and a mode change
    rig.stream = None
    ack = rig.command(400, 0, 21196)
    assert ack is not None and ack.result == m.MAV_RESULT_ACCEPTED
    assert rig.wait("HEARTBEAT", timeout=1.5) is not None
    assert rig.wait("LOCAL_POSITION_NED", timeout=0.5) is not None
