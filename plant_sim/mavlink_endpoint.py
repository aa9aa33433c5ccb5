"""The simulated PX4's MAVLink endpoint: decode what arrives on each transport, answer commands,
feed setpoints to the commander, and stream telemetry at PX4-like rates.

MAVLink 2, common dialect, vehicle sysid 1 / compid 1 (configurable). One parser, one encoder
(sequence numbers) and one stream schedule per transport ("link"), like PX4's mavlink instances.

Hostile input never raises and never corrupts state: every datagram is scanned for frames; bad
CRCs, truncated frames, unknown ids, wrong targets, NaN/inf fields and invalid quaternions are
*counted*: :meth:`MavlinkEndpoint.stats` in process, and over the wire as STATUSTEXT lines in
answer to the sim-specific command :data:`CMD_REPORT_COUNTERS`.
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

os.environ["MAVLINK20"] = "1"

from fastcrc.crc16 import mcrf4xx  # noqa: E402

from plant_sim.autopilot.commander import (  # noqa: E402
    RESULT_ACCEPTED, RESULT_DENIED, RESULT_UNSUPPORTED, Commander, FlightMode, OffboardAttitude, OffboardPosition, Outcome, SEV_INFO, SEV_WARNING)
from plant_sim.autopilot.params_store import ParamError  # noqa: E402
from plant_sim.telemetry import (  # noqa: E402
    API_LINK_RATES_HZ, GCS_LINK_RATES_HZ, MSG_ATTITUDE, MSG_ATTITUDE_QUATERNION, MSG_ATTITUDE_TARGET, MSG_AUTOPILOT_VERSION,
    MSG_BATTERY_STATUS, MSG_EXTENDED_SYS_STATE, MSG_GLOBAL_POSITION_INT, MSG_HEARTBEAT, MSG_HOME_POSITION,
    MSG_LOCAL_POSITION_NED, MSG_STATUSTEXT, MSG_SYS_STATUS, MSG_SYSTEM_TIME, MSG_VFR_HUD, STREAMABLE,
    FrameEncoder, LocalEstimate, StreamSchedule, mavlink, pack_plan, quaternion_to_euler, yaw_of)

m = mavlink

#: A sim-specific command (in MAVLink's user range 31000–31999): reply with the hostile-input
#: counters as STATUSTEXT lines and ACK ACCEPTED.
CMD_REPORT_COUNTERS = 31000

#: PX4 force-arm/disarm magic (param2 of MAV_CMD_COMPONENT_ARM_DISARM).
FORCE_MAGIC = 21196

SENSORS_PRESENT = (m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | m.MAV_SYS_STATUS_SENSOR_3D_MAG | m.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | m.MAV_SYS_STATUS_SENSOR_VISION_POSITION | m.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | m.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | m.MAV_SYS_STATUS_SENSOR_YAW_POSITION
                   | m.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | m.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                   | m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | m.MAV_SYS_STATUS_AHRS
                   | m.MAV_SYS_STATUS_SENSOR_BATTERY | m.MAV_SYS_STATUS_PREARM_CHECK)
POSITION_SENSORS = m.MAV_SYS_STATUS_SENSOR_VISION_POSITION

CAPABILITIES = (m.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | m.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | m.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED | m.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | m.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)
FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # PX4 v1.15.0 release

# SET_ATTITUDE_TARGET type_mask bits (PX4 semantics, see reference/px4_mavlink.md)
ATT_ROLL_RATE_IGNORE, ATT_PITCH_RATE_IGNORE, ATT_YAW_RATE_IGNORE = 1, 2, 4
ATT_THRUST_BODY_SET, ATT_THROTTLE_IGNORE, ATT_ATTITUDE_IGNORE = 32, 64, 128

# SET_POSITION_TARGET_LOCAL_NED type_mask bits
POS_IGNORE = (1, 2, 4)
VEL_IGNORE = (8, 16, 32)
ACC_IGNORE = (64, 128, 256)
FORCE_SET, YAW_IGNORE, YAW_RATE_IGNORE = 512, 1024, 2048

_EARTH_RADIUS_M = 6378137.0
isfinite = math.isfinite


# --------------------------------------------------------------------------------------------
# parsing
@dataclass(slots=True)
class Frame:
    """One decoded frame: message id, sender ids, the decoded message (:class:`Decoded`)."""

    msgid: int
    sysid: int
    compid: int
    msg: Any


class Decoded:
    """A decoded message: its fields as attributes (pymavlink's names), ``get_type()`` its name.

    Lighter than a pymavlink message object (the fast path decodes ≈ 100 frames per simulated
    second); arrays are lists, char fields str."""

    __slots__ = ("__dict__",)

    def __init__(self, msgname: str, fields: dict[str, Any]) -> None:
        self.__dict__.update(fields)
        self.__dict__["_msgname"] = msgname

    def get_type(self) -> str:
        return self._msgname  # type: ignore[attr-defined]

    def __repr__(self) -> str:
        fields = {k: v for k, v in self.__dict__.items() if k != "_msgname"}
        return f"{self._msgname} {fields}"  # type: ignore[attr-defined]


class _UnpackPlan:
    __slots__ = ("name", "struct", "size", "items", "crc_extra", "simple_names")

    def __init__(self, msgid: int) -> None:
        plan = pack_plan(msgid)
        cls = plan.cls
        self.name = cls.msgname
        self.struct = plan.struct
        self.size = plan.struct.size
        self.items = tuple((cls.fieldnames[d], length, is_char) for d, length, is_char in plan.items)
        self.crc_extra = plan.crc_extra
        simple = all(length == 0 and not is_char for _, length, is_char in self.items)
        self.simple_names = tuple(name for name, _, _ in self.items) if simple else None

    def decode(self, payload: bytes) -> Decoded:
        if len(payload) < self.size:
            payload = payload + bytes(self.size - len(payload))  # MAVLink 2 zero-truncation
        elif len(payload) > self.size:
            payload = payload[:self.size]  # extensions this dialect does not know
        values = self.struct.unpack(payload)
        if self.simple_names is not None:
            return Decoded(self.name, dict(zip(self.simple_names, values)))
        fields: dict[str, Any] = {}
        pos = 0
        for name, length, is_char in self.items:
            if length:
                fields[name] = list(values[pos:pos + length])
                pos += length
            elif is_char:
                fields[name] = values[pos].split(b"\x00", 1)[0].decode("utf-8", "replace")
                pos += 1
            else:
                fields[name] = values[pos]
                pos += 1
        return Decoded(self.name, fields)


_UNPACK: dict[int, _UnpackPlan] = {}


def _unpack_plan(msgid: int) -> _UnpackPlan | None:
    plan = _UNPACK.get(msgid)
    if plan is None:
        if msgid not in mavlink.mavlink_map:
            return None
        plan = _UNPACK[msgid] = _UnpackPlan(msgid)
    return plan


class FrameParser:
    """Decodes whole datagrams into frames (MAVLink 2 and 1); never raises.

    Counters: ``frames`` decoded, ``bad_crc``, ``truncated`` (a start byte whose frame would run
    past the datagram end), ``unknown_msgid``, ``garbage_bytes`` (bytes outside any valid frame),
    ``decode_errors``, ``oversize_bytes`` (beyond :attr:`MAX_SCAN_BYTES`).
    Frames do not span datagrams (UDP / in-memory datagram semantics).
    """

    def __init__(self) -> None:
        self.counters = {"datagrams": 0, "frames": 0, "bad_crc": 0, "truncated": 0, "unknown_msgid": 0,
                         "garbage_bytes": 0, "decode_errors": 0, "signed": 0, "oversize_bytes": 0}

    #: bytes of one datagram that are scanned at most (MAVLink datagrams are ≤ ~1.5 kB; a huge
    #: one must not stall the real-time loop); the rest is counted as ``oversize_bytes``
    MAX_SCAN_BYTES = 8192

    def parse(self, data: bytes) -> list[Frame]:
        c = self.counters
        c["datagrams"] += 1
        out: list[Frame] = []
        n = len(data)
        if n > self.MAX_SCAN_BYTES:
            c["oversize_bytes"] += n - self.MAX_SCAN_BYTES
            data = data[:self.MAX_SCAN_BYTES]
            n = self.MAX_SCAN_BYTES
        i = 0
        find = data.find
        while i < n:
            b = data[i]
            if b != 0xFD and b != 0xFE:  # skip to the next start-of-frame byte (C speed)
                j2, j1 = find(b"\xfd", i), find(b"\xfe", i)
                j = min(j2 if j2 >= 0 else n, j1 if j1 >= 0 else n)
                c["garbage_bytes"] += j - i
                i = j
                continue
            if b == 0xFD:
                if i + 10 > n:
                    c["truncated"] += 1
                    c["garbage_bytes"] += n - i
                    break
                plen = data[i + 1]
                incompat = data[i + 2]
                end = i + 10 + plen + 2
                if incompat & ~0x01:  # unknown incompatibility flag: cannot parse (spec: drop)
                    c["garbage_bytes"] += 1
                    i += 1
                    continue
                if incompat & 0x01:
                    end += 13
                msgid = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
                header_end = i + 10
            else:
                if i + 6 > n:
                    c["truncated"] += 1
                    c["garbage_bytes"] += n - i
                    break
                plen = data[i + 1]
                end = i + 6 + plen + 2
                msgid = data[i + 5]
                header_end = i + 6
                incompat = 0
            if end > n:  # cut by the datagram's end (or a stray start byte): keep scanning
                c["truncated"] += 1
                c["garbage_bytes"] += 1
                i += 1
                continue
            plan = _unpack_plan(msgid)
            if plan is None:
                c["unknown_msgid"] += 1
                i += 1
                continue
            payload_end = header_end + plen
            crc = mcrf4xx(plan.crc_extra, mcrf4xx(data[i + 1:payload_end]))
            if crc != (data[payload_end] | (data[payload_end + 1] << 8)):
                c["bad_crc"] += 1
                i += 1
                continue
            if b == 0xFD:
                sysid, compid = data[i + 5], data[i + 6]
            else:
                sysid, compid = data[i + 3], data[i + 4]
            if incompat & 0x01:
                c["signed"] += 1  # accepted unverified: the sim has no signing key (PX4 default)
            try:
                msg = plan.decode(data[header_end:payload_end])
            except (struct.error, ValueError, TypeError):
                c["decode_errors"] += 1
                i = end
                continue
            c["frames"] += 1
            out.append(Frame(msgid, sysid, compid, msg))
            i = end
        return out


# --------------------------------------------------------------------------------------------
# links
class Link:
    """One transport with its own parser, encoder (sequence) and stream schedule."""

    def __init__(self, name: str, transport, rates_hz: Mapping[int, float], sysid: int, compid: int,
                 start_s: float) -> None:
        self.name = name
        self.transport = transport
        self.parser = FrameParser()
        self.encoder = FrameEncoder(sysid, compid)
        self.schedule = StreamSchedule(dict(rates_hz), start_s)
        self.outbox: list[bytes] = []
        self.send_errors = 0
        self.bytes_out = 0

    def queue(self, msgid: int, *fields) -> None:
        self.outbox.append(self.encoder.encode(msgid, *fields))

    #: frames queued at one instant leave together, in datagrams of at most this many bytes
    MAX_DATAGRAM = 1400

    def flush(self) -> None:
        if not self.outbox:
            return
        frames, self.outbox = self.outbox, []
        batch: list[bytes] = []
        size = 0
        for frame in frames:
            if batch and size + len(frame) > self.MAX_DATAGRAM:
                self._send(b"".join(batch))
                batch, size = [], 0
            batch.append(frame)
            size += len(frame)
        self._send(b"".join(batch))

    def _send(self, data: bytes) -> None:
        try:
            self.transport.send(data)
            self.bytes_out += len(data)
        except OSError:
            self.send_errors += 1


def _finite(x: float) -> bool:
    return x == x and x not in (math.inf, -math.inf)


def _rotate_yaw(v: Sequence[float], yaw: float) -> tuple[float, float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


class MavlinkEndpoint:
    """PX4-on-the-wire for one simulated vehicle (see module docstring).

    ``transports`` maps a link name ("api", "gcs", ...) to a Transport; ``rates_hz`` maps a link
    name to its default stream rates (message id → Hz; default: API rates for every link, GCS rates
    for a link named "gcs"). ``estimate`` is the shared onboard estimate (LOCAL_POSITION_NED).
    ``stream_phase_s`` offsets every stream's due times (all streams share one phase, so a
    1 Hz and a 50 Hz stream fall on the same instants). Time is ``vehicle.t`` (simulated seconds).
    """

    def __init__(self, vehicle, commander: Commander, transports: Mapping[str, Any] | Sequence[Any], *,
                 sysid: int = 1, compid: int = 1, rates_hz: Mapping[str, Mapping[int, float]] | None = None,
                 estimate: LocalEstimate | None = None, home_lat_deg: float = 47.397742,
                 home_lon_deg: float = 8.545594, home_alt_m: float = 488.0, stream_phase_s: float = 0.0) -> None:
        self.vehicle = vehicle
        self.commander = commander
        self.sysid = sysid
        self.compid = compid
        self.estimate = estimate if estimate is not None else commander.estimate
        self.home_lat_deg = home_lat_deg
        self.home_lon_deg = home_lon_deg
        self.home_alt_m = home_alt_m
        if not isinstance(transports, Mapping):
            transports = {f"link{i}": t for i, t in enumerate(transports)}
        now = float(vehicle.t)
        self.links: list[Link] = []
        for name, transport in transports.items():
            rates = (rates_hz or {}).get(name)
            if rates is None:
                rates = GCS_LINK_RATES_HZ if name == "gcs" else API_LINK_RATES_HZ
            self.links.append(Link(name, transport, rates, sysid, compid, now + stream_phase_s))
        self.counters: dict[str, int] = {
            "wrong_target": 0, "rejected_setpoints": 0, "nan_fields": 0, "bad_quaternion": 0,
            "thrust_clamped": 0, "throttle_ignored": 0, "unsupported_commands": 0, "handler_errors": 0,
            "param_rejected": 0, "unsupported_frame": 0,
        }
        self.peers: dict[tuple[int, int], float] = {}
        self.service_t: float | None = None  # set by SimRuntime around each service point
        self._last_status: tuple = (commander.mode, commander.armed, commander.failsafe)
        self._consumed_mAh = 0.0
        self._last_battery_t = now
        self._handlers = {
            m.MAVLINK_MSG_ID_HEARTBEAT: self._on_heartbeat,
            m.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            m.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            m.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode,
            m.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET: self._on_set_attitude_target,
            m.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: self._on_set_position_target_local_ned,
            m.MAVLINK_MSG_ID_PING: self._on_ping,
            m.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            m.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: self._on_param_request_list,
            m.MAVLINK_MSG_ID_PARAM_REQUEST_READ: self._on_param_request_read,
            m.MAVLINK_MSG_ID_PARAM_SET: self._on_param_set,
        }

    # ------------------------------------------------------------------ time
    @property
    def now(self) -> float:
        """Simulated time, s: the runtime's instant while it services us, else ``vehicle.t``."""
        t = self.service_t
        return float(self.vehicle.t) if t is None else t

    def time_boot_ms(self) -> int:
        """Milliseconds since boot (simulated), rounded: due instants like 0.025 s are sums of
        float steps and must not truncate to 24 ms."""
        return int(self.now * 1000.0 + 0.5) & 0xFFFFFFFF

    # ------------------------------------------------------------------ input
    def poll(self) -> int:
        """Drain every transport and handle what arrived; returns the number of frames handled."""
        handled = 0
        for link in self.links:
            try:
                datagrams = link.transport.recv()
            except OSError:
                link.send_errors += 1
                continue
            for data in datagrams:
                link.peer_addr = getattr(data, "addr", None)   # plant_sim.udp.Datagram: its sender
                for frame in link.parser.parse(data):
                    handled += 1
                    self._dispatch(link, frame)
            link.flush()
        self._relay_events()
        return handled

    def _dispatch(self, link: Link, frame: Frame) -> None:
        if frame.sysid == self.sysid and frame.compid == self.compid:
            return  # our own echo (e.g. a broadcast loop)
        self.peers[(frame.sysid, frame.compid)] = self.now
        handler = self._handlers.get(frame.msgid)
        if handler is None:
            return
        try:
            handler(link, frame)
        except (ValueError, TypeError, OverflowError, ArithmeticError, IndexError, KeyError, struct.error):
            self.counters["handler_errors"] += 1

    def _targets_us(self, target_system: int, target_component: int | None = None) -> bool:
        ok = target_system in (0, self.sysid) and (target_component is None or target_component in (0, self.compid))
        if not ok:
            self.counters["wrong_target"] += 1
        return ok

    # ------------------------------------------------------------------ handlers
    def _on_heartbeat(self, link: Link, frame: Frame) -> None:
        if frame.msg.type == m.MAV_TYPE_GCS:
            self.commander.gcs_heartbeat()

    def _ack(self, link: Link, frame: Frame, command: int, result: int, param2: int = 0) -> None:
        link.queue(m.MAVLINK_MSG_ID_COMMAND_ACK, command, result, 0, param2, frame.sysid, frame.compid)

    def _on_command_long(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return  # PX4 ignores commands for other systems/components
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        result = self._run_command(link, frame, msg.command, params)
        self._ack(link, frame, msg.command, result)

    def _on_command_int(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        result = self._run_command(link, frame, msg.command, params)
        self._ack(link, frame, msg.command, result)

    def _run_command(self, link: Link, frame: Frame, command: int, p: Sequence[float]) -> int:
        cmd = self.commander
        if command == m.MAV_CMD_COMPONENT_ARM_DISARM:
            if not _finite(p[0]) or p[0] not in (0.0, 1.0):
                return RESULT_DENIED
            force = abs(p[1] - FORCE_MAGIC) < 0.5
            return self._outcome(cmd.handle_arm(p[0] == 1.0, force))
        if command == m.MAV_CMD_DO_SET_MODE:
            if not (_finite(p[0]) and _finite(p[1]) and _finite(p[2])):
                return RESULT_DENIED
            if not int(p[0]) & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return RESULT_UNSUPPORTED  # PX4 only understands custom modes here
            return self._outcome(cmd.handle_set_mode(int(p[1]), int(p[2])))
        if command == m.MAV_CMD_NAV_TAKEOFF:
            return self._outcome(cmd.handle_takeoff(p[6], self.home_alt_m))
        if command == m.MAV_CMD_NAV_LAND:
            return self._outcome(cmd.handle_land())
        if command == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not (_finite(p[0]) and _finite(p[1])):
                return RESULT_DENIED
            msgid = int(p[0])
            if msgid not in STREAMABLE:
                return RESULT_UNSUPPORTED
            link.schedule.set_interval_us(msgid, p[1], self.now)
            return RESULT_ACCEPTED
        if command == m.MAV_CMD_GET_MESSAGE_INTERVAL:
            if not _finite(p[0]):
                return RESULT_DENIED
            interval = link.schedule.interval_s(int(p[0]))
            link.queue(m.MAVLINK_MSG_ID_MESSAGE_INTERVAL, int(p[0]) & 0xFFFF,
                       -1 if interval is None else int(interval * 1e6))
            return RESULT_ACCEPTED
        if command == m.MAV_CMD_REQUEST_MESSAGE:
            if not _finite(p[0]):
                return RESULT_DENIED
            return RESULT_ACCEPTED if self._send_one(link, int(p[0])) else RESULT_UNSUPPORTED
        if command == m.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send_one(link, MSG_AUTOPILOT_VERSION)
            return RESULT_ACCEPTED
        if command == CMD_REPORT_COUNTERS:
            for line in self.counter_lines():
                link.queue(MSG_STATUSTEXT, SEV_INFO, line[:50].encode(), 0, 0)
            return RESULT_ACCEPTED
        self.counters["unsupported_commands"] += 1
        return RESULT_UNSUPPORTED

    def _outcome(self, outcome: Outcome) -> int:
        return outcome.result

    def _on_set_mode(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system):
            return
        if msg.base_mode & m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            main = (msg.custom_mode >> 16) & 0xFF
            sub = (msg.custom_mode >> 24) & 0xFF
            self.commander.handle_set_mode(main, sub)

    def _on_set_attitude_target(self, link: Link, frame: Frame) -> None:
        """PX4 mavlink_receiver semantics; every refusal is counted."""
        msg = frame.msg
        c = self.counters
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        mask = msg.type_mask
        if mask & ATT_THRUST_BODY_SET:
            c["rejected_setpoints"] += 1  # 3-D thrust_body is not in this dialect's message
            return
        if mask & ATT_THROTTLE_IGNORE:
            c["throttle_ignored"] += 1  # attitude without thrust is not a signal (PX4 fix)
            c["rejected_setpoints"] += 1
            return
        thrust = msg.thrust
        if not isfinite(thrust):
            c["nan_fields"] += 1
            c["rejected_setpoints"] += 1
            return
        if thrust < 0.0 or thrust > 1.0:
            c["thrust_clamped"] += 1
            thrust = min(max(thrust, 0.0), 1.0)
        rates_used = not (mask & ATT_ROLL_RATE_IGNORE or mask & ATT_PITCH_RATE_IGNORE)
        yaw_rate_used = not mask & ATT_YAW_RATE_IGNORE
        rates = None
        if rates_used:
            yaw_rate = msg.body_yaw_rate if yaw_rate_used else 0.0
            rates = (msg.body_roll_rate, msg.body_pitch_rate, yaw_rate)
            if not (isfinite(rates[0]) and isfinite(rates[1]) and isfinite(rates[2])):
                c["nan_fields"] += 1
                c["rejected_setpoints"] += 1
                return
        yaw_rate_ff = msg.body_yaw_rate if yaw_rate_used else 0.0
        if not isfinite(yaw_rate_ff):
            c["nan_fields"] += 1
            c["rejected_setpoints"] += 1
            return
        q = None
        if not mask & ATT_ATTITUDE_IGNORE:
            q = msg.q
            n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
            if not isfinite(n2):  # finite sum of squares ⇔ all four finite (or absurdly large)
                c["nan_fields"] += 1
                c["rejected_setpoints"] += 1
                return
            norm = math.sqrt(n2)
            if abs(norm - 1.0) > 0.1:
                c["bad_quaternion"] += 1
                c["rejected_setpoints"] += 1
                return
            q = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)
        elif rates is None:
            c["rejected_setpoints"] += 1  # neither attitude nor rates: nothing to fly
            return
        self.commander.note_setpoint_source((link.name, frame.sysid, frame.compid, getattr(link, "peer_addr", None)))
        self.commander.offboard_attitude_setpoint(OffboardAttitude(q, rates, yaw_rate_ff, thrust))

    def _on_set_position_target_local_ned(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        c = self.counters
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        if msg.coordinate_frame not in (m.MAV_FRAME_LOCAL_NED, m.MAV_FRAME_BODY_NED):
            c["unsupported_frame"] += 1
            c["rejected_setpoints"] += 1
            return
        mask = msg.type_mask
        if mask & FORCE_SET:
            c["rejected_setpoints"] += 1
            return

        def pick(values, bits):
            return tuple(float(v) if not mask & bit else math.nan for v, bit in zip(values, bits))

        pos = pick((msg.x, msg.y, msg.z), POS_IGNORE)
        vel = pick((msg.vx, msg.vy, msg.vz), VEL_IGNORE)
        acc = pick((msg.afx, msg.afy, msg.afz), ACC_IGNORE)
        yaw = float(msg.yaw) if not mask & YAW_IGNORE else math.nan
        yaw_rate = float(msg.yaw_rate) if not mask & YAW_RATE_IGNORE else math.nan
        given = [v for v in pos + vel + acc + (yaw, yaw_rate) if v == v]
        if any(v in (math.inf, -math.inf) for v in given):
            c["nan_fields"] += 1
            c["rejected_setpoints"] += 1
            return
        if not any(v == v for v in pos + vel + acc):
            c["rejected_setpoints"] += 1
            return
        if msg.coordinate_frame == m.MAV_FRAME_BODY_NED:
            heading = yaw_of(self.estimate.q_wxyz)
            here = self.estimate.position_ned
            rel = _rotate_yaw(tuple(0.0 if v != v else v for v in pos), heading)
            pos = tuple(math.nan if p != p else here[i] + rel[i] for i, p in enumerate(pos))
            vel = tuple(math.nan if a != a else b for a, b in zip(vel, _rotate_yaw(
                tuple(0.0 if v != v else v for v in vel), heading)))
            acc = tuple(math.nan if a != a else b for a, b in zip(acc, _rotate_yaw(
                tuple(0.0 if v != v else v for v in acc), heading)))
            if yaw == yaw:
                yaw += heading
        self.commander.note_setpoint_source((link.name, frame.sysid, frame.compid, getattr(link, "peer_addr", None)))
        self.commander.offboard_position_setpoint(OffboardPosition(pos, vel, acc, yaw, yaw_rate))

    def _on_ping(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if msg.target_system == 0 and msg.target_component == 0:  # a request, not a reply
            link.queue(m.MAVLINK_MSG_ID_PING, msg.time_usec, msg.seq, frame.sysid, frame.compid)

    def _on_timesync(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if msg.tc1 == 0:  # a request: answer with our time in ns
            link.queue(m.MAVLINK_MSG_ID_TIMESYNC, int(self.now * 1e9), msg.ts1)

    # ------------------------------------------------------------------ parameters
    def _param_value(self, link: Link, name: str) -> None:
        store = self.commander.params
        spec = store.spec(name)
        value = store.get(name)
        if spec.is_int:  # PX4 bytewise encoding: the int32's bytes in the float field
            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        else:
            wire = value
        link.queue(m.MAVLINK_MSG_ID_PARAM_VALUE, name.encode(), wire, spec.mav_type, len(store),
                   store.index_of(name))

    def _on_param_request_list(self, link: Link, frame: Frame) -> None:
        if not self._targets_us(frame.msg.target_system, frame.msg.target_component):
            return
        for name in self.commander.params.names:
            self._param_value(link, name)

    def _on_param_request_read(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        store = self.commander.params
        name = msg.param_id
        if msg.param_index >= 0:
            if msg.param_index >= len(store):
                self.counters["param_rejected"] += 1
                return
            name = store.names[msg.param_index]
        if name not in store:
            self.counters["param_rejected"] += 1
            return
        self._param_value(link, name)

    def _on_param_set(self, link: Link, frame: Frame) -> None:
        msg = frame.msg
        if not self._targets_us(msg.target_system, msg.target_component):
            return
        store = self.commander.params
        name = msg.param_id
        if name not in store:
            self.counters["param_rejected"] += 1
            self._statustext(SEV_WARNING, f"Param {name[:16]} unknown")
            return
        value = float(msg.param_value)
        if store.spec(name).is_int:
            as_int = struct.unpack("<i", struct.pack("<f", msg.param_value))[0]
            spec = store.spec(name)
            if spec.min <= as_int <= spec.max:
                value = float(as_int)  # bytewise (PX4/MAVSDK); else a C-cast float from a simple client
        try:
            store.set(name, value)
        except ParamError as exc:
            self.counters["param_rejected"] += 1
            self._statustext(SEV_WARNING, f"Param rejected: {exc}")
        self._param_value(link, name)  # always answer with the value now in force

    # ------------------------------------------------------------------ output
    def _statustext(self, severity: int, text: str) -> None:
        data = text[:50].encode("utf-8", "replace")[:50]
        for link in self.links:
            link.queue(MSG_STATUSTEXT, severity, data, 0, 0)

    def _relay_events(self) -> None:
        if not self.commander.has_events:
            return
        for severity, text in self.commander.drain_events():
            self._statustext(severity, text)

    def next_due(self) -> float:
        """Earliest simulated time at which any stream is due."""
        return min((link.schedule.next_due() for link in self.links), default=math.inf)

    def emit_due(self) -> int:
        """Send every stream that is due now (plus pending STATUSTEXT); returns frames sent."""
        now = self.now
        self._relay_events()
        sent = 0
        cache: dict[int, tuple] = {}
        cmd = self.commander
        status = (cmd.mode, cmd.armed, cmd.failsafe)
        status_changed = status != self._last_status
        if status_changed:
            self._last_status = status
        for link in self.links:
            due = link.schedule.due(now)
            if status_changed and MSG_HEARTBEAT not in due and link.schedule.interval_s(MSG_HEARTBEAT):
                due.insert(0, MSG_HEARTBEAT)  # announce mode/arming changes at once (1 Hz otherwise)
            for msgid in due:
                fields = cache.get(msgid)
                if fields is None:
                    fields = cache[msgid] = self._build(msgid)
                if fields is not None:
                    link.queue(msgid, *fields)
                    sent += 1
            if link.outbox:
                link.flush()
        return sent

    def _send_one(self, link: Link, msgid: int) -> bool:
        fields = self._build(msgid)
        if fields is None:
            return False
        link.queue(msgid, *fields)
        return True

    def send_statustext(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT on every link (sent with the next poll/emit)."""
        self._statustext(severity, text)

    # ------------------------------------------------------------------ message builders
    def _build(self, msgid: int) -> tuple | None:
        builder = _BUILDERS.get(msgid)
        return builder(self) if builder is not None else None

    def _b_heartbeat(self) -> tuple:
        cmd = self.commander
        base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if cmd.armed:
            base |= m.MAV_MODE_FLAG_SAFETY_ARMED
        if cmd.mode is FlightMode.MANUAL:
            base |= m.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | m.MAV_MODE_FLAG_STABILIZE_ENABLED
        else:
            base |= m.MAV_MODE_FLAG_AUTO_ENABLED | m.MAV_MODE_FLAG_GUIDED_ENABLED | m.MAV_MODE_FLAG_STABILIZE_ENABLED
        return (m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4, base, cmd.mode.custom_mode, cmd.system_status, 3)

    def _b_local_position(self) -> tuple:
        e = self.estimate
        p, v = e.position_ned, e.velocity_ned
        return (self.time_boot_ms(), p[0], p[1], p[2], v[0], v[1], v[2])

    def _attitude_source(self):
        """(q_wxyz, omega_frd) now: the onboard estimate if it was refreshed this instant (it carries
        the true attitude, as PX4's IMU-based attitude is good), else the vehicle's state."""
        e = self.estimate
        if e.omega_frd is not None and e.refreshed_at == self.now:
            return e.q_wxyz, e.omega_frd
        state = self.vehicle.state
        return state.q_wxyz, state.omega_frd

    def _b_attitude_quaternion(self) -> tuple:
        q, w = self._attitude_source()
        return (self.time_boot_ms(), float(q[0]), float(q[1]), float(q[2]), float(q[3]),
                float(w[0]), float(w[1]), float(w[2]), [0.0, 0.0, 0.0, 0.0])

    def _b_attitude(self) -> tuple:
        q, w = self._attitude_source()
        roll, pitch, yaw = quaternion_to_euler([float(c) for c in q])
        return (self.time_boot_ms(), roll, pitch, yaw, float(w[0]), float(w[1]), float(w[2]))

    def _b_attitude_target(self) -> tuple:
        mask, q, rates, thrust = self.commander.applied
        return (self.time_boot_ms(), mask, list(q), rates[0], rates[1], rates[2], thrust)

    def _battery(self) -> tuple[float, float, int]:
        state = self.vehicle.state
        volts = float(getattr(state, "battery_voltage_V", 0.0))
        amps = float(getattr(state, "battery_current_A", 0.0))
        now = self.now
        self._consumed_mAh += max(now - self._last_battery_t, 0.0) * amps / 3.6
        self._last_battery_t = now
        remaining = getattr(state, "battery_remaining", None)
        if remaining is None:
            params = getattr(self.vehicle, "params", None)
            capacity = getattr(params, "battery_capacity_mAh", None) or getattr(params, "capacity_mAh", None)
            remaining = 1.0 - self._consumed_mAh / capacity if capacity else -1.0
        pct = -1 if remaining < 0 else int(round(min(max(remaining, 0.0), 1.0) * 100))
        return volts, amps, pct

    def _b_sys_status(self) -> tuple:
        cmd = self.commander
        volts, amps, pct = self._battery()
        health = SENSORS_PRESENT
        if not cmd.estimate.valid(self.now):
            health &= ~POSITION_SENSORS
        if not cmd.prearm_ok:
            health &= ~m.MAV_SYS_STATUS_PREARM_CHECK
        drops = sum(link.parser.counters["bad_crc"] for link in self.links)
        return (SENSORS_PRESENT, SENSORS_PRESENT, health, 100, min(int(volts * 1000), 65534),
                max(min(int(amps * 100), 32767), -1), pct, 0, min(drops, 65535), 0, 0, 0, 0, 0, 0, 0)

    def _b_battery_status(self) -> tuple:
        volts, amps, pct = self._battery()
        millivolts = int(volts * 1000)
        cells = [65535] * 10
        ext = [0, 0, 0, 0]
        if millivolts < 65535:
            cells[0] = millivolts
        return (0, m.MAV_BATTERY_FUNCTION_ALL, m.MAV_BATTERY_TYPE_LIPO, 32767, cells,
                max(min(int(amps * 100), 32767), -1), int(self._consumed_mAh), -1, pct, 0, 0, ext, 0, 0)

    def _b_extended_sys_state(self) -> tuple:
        return (m.MAV_VTOL_STATE_UNDEFINED, self.commander.landed_state)

    def _global(self, ned: Sequence[float]) -> tuple[int, int, int]:
        lat = self.home_lat_deg + math.degrees(ned[0] / _EARTH_RADIUS_M)
        lon = self.home_lon_deg + math.degrees(ned[1] / (_EARTH_RADIUS_M * math.cos(math.radians(self.home_lat_deg))))
        return int(lat * 1e7), int(lon * 1e7), int((self.home_alt_m - ned[2]) * 1000)

    def _b_home_position(self) -> tuple:
        home = self.commander.home_ned
        lat, lon, alt = self._global(home)
        return (lat, lon, alt, home[0], home[1], home[2], [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
                int(self.vehicle.t * 1e6))

    def _b_global_position_int(self) -> tuple:
        e = self.estimate
        lat, lon, alt = self._global(e.position_ned)
        rel = int((self.commander.home_ned[2] - e.position_ned[2]) * 1000)
        hdg = int(math.degrees(yaw_of(e.q_wxyz)) % 360.0 * 100) % 36000
        v = e.velocity_ned
        clamp = lambda x: max(min(int(x * 100), 32767), -32768)  # noqa: E731
        return (self.time_boot_ms(), lat, lon, alt, rel, clamp(v[0]), clamp(v[1]), clamp(v[2]), hdg)

    def _b_vfr_hud(self) -> tuple:
        e = self.estimate
        v = e.velocity_ned
        heading = int(math.degrees(yaw_of(e.q_wxyz)) % 360.0)
        throttle = int(min(max(self.commander.applied[3], 0.0), 1.0) * 100)
        ground = math.hypot(v[0], v[1])
        return (ground, ground, heading, throttle, self.home_alt_m - e.position_ned[2], -v[2])

    def _b_autopilot_version(self) -> tuple:
        return (CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
                0x5349_4D00 + self.sysid, [0] * 18)

    def _b_system_time(self) -> tuple:
        return (0, self.time_boot_ms())

    # ------------------------------------------------------------------ counters
    def stats(self) -> dict[str, int]:
        """Hostile-input and link counters (parser counters summed over links, plus endpoint ones)."""
        out: dict[str, int] = dict(self.counters)
        for link in self.links:
            for key, value in link.parser.counters.items():
                out[key] = out.get(key, 0) + value
            out["send_errors"] = out.get("send_errors", 0) + link.send_errors
        return out

    def counter_lines(self) -> list[str]:
        items = [f"{k}={v}" for k, v in self.stats().items()]
        lines, line = [], "sim:"
        for item in items:
            if len(line) + len(item) + 1 > 50:
                lines.append(line)
                line = "sim:"
            line += " " + item
        lines.append(line)
        return lines


_BUILDERS = {
    MSG_HEARTBEAT: MavlinkEndpoint._b_heartbeat,
    MSG_LOCAL_POSITION_NED: MavlinkEndpoint._b_local_position,
    MSG_ATTITUDE_QUATERNION: MavlinkEndpoint._b_attitude_quaternion,
    MSG_ATTITUDE: MavlinkEndpoint._b_attitude,
    MSG_ATTITUDE_TARGET: MavlinkEndpoint._b_attitude_target,
    MSG_SYS_STATUS: MavlinkEndpoint._b_sys_status,
    MSG_BATTERY_STATUS: MavlinkEndpoint._b_battery_status,
    MSG_EXTENDED_SYS_STATE: MavlinkEndpoint._b_extended_sys_state,
    MSG_HOME_POSITION: MavlinkEndpoint._b_home_position,
    MSG_GLOBAL_POSITION_INT: MavlinkEndpoint._b_global_position_int,
    MSG_VFR_HUD: MavlinkEndpoint._b_vfr_hud,
    MSG_AUTOPILOT_VERSION: MavlinkEndpoint._b_autopilot_version,
    MSG_SYSTEM_TIME: MavlinkEndpoint._b_system_time,
}

__all__ = ["MavlinkEndpoint", "FrameParser", "Frame", "Link", "CMD_REPORT_COUNTERS", "FORCE_MAGIC"]
