"""Link health on the ground station: telemetry plausibility and link-quality figures and warnings.

:class:`LinkHealth` is a part of :class:`gcs.station.GroundStation` (a mixin; uses its ``link``,
``session``, ``flood_guard``, ``dt`` and ``note_event``):

- every LOCAL_POSITION_NED passes :class:`gcs.plausibility.TelemetryPlausibility` before it enters the
  vehicle state; an implausible one is dropped and raises a telemetry fault (a loud event, Hold);
- :class:`gcs.linkquality.LinkQuality` turns the link's counters into loss %, TIMESYNC delay/jitter,
  late setpoints and flood drops, and warnings over their thresholds (each once as an event).
"""

from __future__ import annotations

import math

from gcs.linkquality import LinkQuality
from gcs.plausibility import TelemetryPlausibility


class LinkHealth:
    """Plausibility gate + link-quality monitor of the station's link."""

    def _init_link_health(self) -> None:
        self.link_quality_monitor = LinkQuality(self.dt)
        self._link_warned: set[str] = set()

    def _install_plausibility(self) -> None:
        """Every LOCAL_POSITION_NED passes :class:`gcs.plausibility.TelemetryPlausibility` before it
        enters the vehicle state; an implausible one is dropped and raises a telemetry fault."""
        self.plausibility = TelemetryPlausibility()
        self.telemetry_faults = 0
        self._fault_pending: str | None = None
        self._fault_event_at = -math.inf
        state = self.link.state
        store = state.set_local_position
        check = self.plausibility.check
        isfinite = math.isfinite

        def set_local_position(now, time_boot_ms, x, y, z, vx, vy, vz):
            if isfinite(x + y + z + vx + vy + vz):   # non-finite: the state rejects (and counts) it
                reason = check(now, time_boot_ms, (x, y, z), (vx, vy, vz))
                if reason is not None:
                    state.rejected += 1
                    self.telemetry_faults += 1
                    if self._fault_pending is None:
                        self._fault_pending = reason
                    return False
            return store(now, time_boot_ms, x, y, z, vx, vy, vz)

        state.set_local_position = set_local_position

    def _handle_telemetry_fault(self, now: float) -> None:
        reason, self._fault_pending = self._fault_pending, None
        if now - self._fault_event_at >= 1.0:   # loud, but one event a second under a stream of them
            self._fault_event_at = now
            self.note_event(2, f"TELEMETRY FAULT: {reason} (sample rejected; {self.telemetry_faults} so far)")
        self.session.telemetry_fault(now, reason)

    def link_quality(self) -> dict:
        """Loss %, TIMESYNC delay/jitter, late setpoints, flood drops, plausibility rejections, and the
        warnings over their thresholds: ``{"figures": {...}, "warnings": [...]}``."""
        fig = self.link_quality_monitor.figures(self.link.stats, self.flood_guard.counters)
        fig["telemetry_rejected"] = float(self.plausibility.counters.rejected_total)
        warnings = self.link_quality_monitor.warnings(fig)
        if fig["telemetry_rejected"]:
            warnings.append(f"{fig['telemetry_rejected']:.0f} implausible telemetry sample(s) rejected")
        return {"figures": fig, "warnings": warnings}

    def link_quality_extra(self) -> dict:
        """The link-quality figures for results.json ``extra`` (``link_*`` keys, ``link_warnings``)."""
        lq = self.link_quality()
        out: dict = {f"link_{k}": v for k, v in lq["figures"].items()}
        out["link_warnings"] = list(lq["warnings"])
        return out

    def _warn_link(self, now: float) -> None:
        """Each link-quality warning once as an event when it first appears (loud, not repeated)."""
        for w in self.link_quality()["warnings"]:
            kind = " ".join(word for word in w.split()[:3] if not any(ch.isdigit() for ch in word))
            if kind not in self._link_warned:
                self._link_warned.add(kind)
                self.note_event(4, f"LINK QUALITY: {w}")
