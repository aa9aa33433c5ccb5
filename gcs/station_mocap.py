"""Direct motion capture on the ground station: the pose trigger and position source.

:class:`MocapAttachment` is a part of :class:`gcs.station.GroundStation` (a mixin; uses its ``link``,
``session`` and ``note_event``). With a source attached (``poll() -> [MocapPose]``, ``fileno()``,
e.g. :class:`gcs.mocap.natnet.NatNetSource`) each pose triggers a control step and, with
``forward``, goes on to PX4 as ODOMETRY (external vision). Frames/units: NED (m), q (w, x, y, z)
body FRD → local; times in s on the station clock.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from gcs.offboard import AIRBORNE_STATES


class MocapAttachment:
    """The attached mocap source, its latest pose and its loss detector."""

    def _init_mocap(self) -> None:
        self.mocap = None
        self.mocap_timeout_s = 0.2
        self.mocap_forward = True
        self._mocap_pose = None            # latest gcs.mocap.MocapPose
        self._mocap_lost = False
        self.mocap_poses = 0
        self.ev_forwarded = 0

    def attach_mocap(self, source, forward: bool = True, timeout_s: float = 0.2) -> None:
        """Close the loop on ``source`` (``poll() -> [MocapPose]``, ``fileno()``, e.g.
        :class:`gcs.mocap.natnet.NatNetSource`): each pose triggers a control step; with ``forward``
        it goes on to PX4 as ODOMETRY (external vision); no pose for ``timeout_s`` while airborne is
        a fault and the station commands Hold."""
        self.mocap = source
        self.mocap_forward = bool(forward)
        self.mocap_timeout_s = float(timeout_s)

    def mocap_fileno(self) -> int | None:
        """The mocap's wake-up handle for the real-time runner's ``select`` (None: no mocap)."""
        return self.mocap.fileno() if self.mocap is not None else None

    def _poll_mocap(self) -> None:
        try:
            poses = self.mocap.poll()
        except Exception as exc:
            self.note_event(3, f"mocap read failed: {exc}")
            return
        for pose in poses:
            self._mocap_pose = pose
            self.mocap_poses += 1
            if self.mocap_forward:
                self._forward_external_vision(pose)
        if poses and self._mocap_lost:
            self._mocap_lost = False
            self.note_event(5, "mocap back")

    def _forward_external_vision(self, pose) -> None:
        """The pose to PX4 as ODOMETRY, as its external-vision guide asks: frame_id MAV_FRAME_LOCAL_FRD
        (the mocap's heading is not north), child_frame_id MAV_FRAME_BODY_FRD, q body → local,
        velocities and covariances unknown (NaN), estimator type MOCAP; sent on arrival, so at the
        mocap rate. PX4 maps it to vehicle_visual_odometry (EKF2_EV_CTRL)."""
        link = self.link
        nan = math.nan
        mav = link.mav
        try:
            link.send(mav.odometry_encode(
                int(max(pose.t, 0.0) * 1e6), mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD,
                *pose.position_ned, list(pose.q_wxyz), nan, nan, nan, nan, nan, nan,
                [nan] + [0.0] * 20, [nan] + [0.0] * 20, 0, mavlink.MAV_ESTIMATOR_TYPE_MOCAP, 100))
            self.ev_forwarded += 1
        except Exception as exc:
            self.note_event(3, f"external vision forward failed: {exc}")

    def _check_mocap(self, now: float) -> None:
        pose = self._mocap_pose
        age = now - pose.received if pose is not None else math.inf
        if age <= self.mocap_timeout_s or self._mocap_lost:
            return
        if pose is None and self.session.state not in AIRBORNE_STATES:
            return   # not seen yet on the ground: preflight waits (no fault before the first pose)
        self._mocap_lost = True
        self.note_event(2, f"MOCAP LOST: no pose for {age * 1e3:.0f} ms; commanding Hold")
        if self.session.state in AIRBORNE_STATES and self.session.state != "HOLD":
            self.session.hold()
