"""Link quality as the station sees it, with warning thresholds: no silent failure.

Figures (all over the flight so far, except where said):

- ``loss_pct``: vehicle frames missing by MAVLink sequence numbers (``GcsLink.stats``), minus the
  frames the station itself dropped on purpose (:class:`gcs.flood.FloodGuard` coalescing);
- ``delay_ms``: median one-way delay = TIMESYNC round trip / 2; ``jitter_ms``: mean absolute
  difference of successive round trips / 2 (RFC 3550's interarrival jitter, on TIMESYNC);
- ``late_setpoints``: control steps whose setpoint left more than ``late_after_periods`` periods
  after the sample time of the pose it used, plus watchdog steps while the GCS controlled the
  vehicle (no pose came: the last setpoint was repeated); ``late_pct`` of the control steps;
- ``flood_dropped`` / ``coalesced``: what the flood guard dropped (counted, never silent).

:meth:`LinkQuality.warnings` names every figure over its threshold (:class:`LinkThresholds`); the
headless summary prints them, the trial runners put the figures in results.json ``extra``, the
dashboard colours them.
"""

from __future__ import annotations

import statistics
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class LinkThresholds:
    loss_pct: float = 5.0
    delay_ms: float = 100.0
    jitter_ms: float = 10.0
    late_pct: float = 5.0
    flood_dropped_per_s: float = 100.0


class LinkQuality:
    def __init__(self, period_s: float, thresholds: LinkThresholds | None = None,
                 late_after_periods: float = 1.5) -> None:
        self.period_s = period_s
        self.thresholds = thresholds or LinkThresholds()
        self.late_after_s = late_after_periods * period_s
        self.rtts_s: deque[float] = deque(maxlen=600)
        self.control_steps = 0
        self.late_setpoints = 0
        self.watchdog_in_control = 0
        self._t0: float | None = None
        self._t_last: float | None = None

    def on_timesync_rtt(self, rtt_s: float) -> None:
        if 0.0 <= rtt_s < 10.0:
            self.rtts_s.append(rtt_s)

    def on_step(self, now: float, controlling: bool, fresh: bool, pose_age_s: float | None) -> None:
        if self._t0 is None:
            self._t0 = now
        self._t_last = now
        if not controlling:
            return
        self.control_steps += 1
        if not fresh:
            self.watchdog_in_control += 1
            self.late_setpoints += 1
        elif pose_age_s is not None and pose_age_s > self.late_after_s:
            self.late_setpoints += 1

    def figures(self, link_stats, guard_counters: dict | None = None) -> dict[str, float]:
        g = guard_counters or {}
        lost = max(0, link_stats.lost - g.get("dropped_vehicle", 0))
        total = link_stats.frames_in + lost
        out: dict[str, float] = {"loss_pct": 100.0 * lost / total if total else 0.0}
        rtts = list(self.rtts_s)
        if rtts:
            out["delay_ms"] = 500.0 * statistics.median(rtts)
        if len(rtts) >= 2:
            out["jitter_ms"] = 500.0 * statistics.fmean(abs(b - a) for a, b in zip(rtts, rtts[1:]))
        out["late_setpoints"] = float(self.late_setpoints)
        out["late_pct"] = 100.0 * self.late_setpoints / self.control_steps if self.control_steps else 0.0
        out["watchdog_steps_in_control"] = float(self.watchdog_in_control)
        out["flood_dropped"] = float(g.get("dropped", 0))
        out["coalesced"] = float(g.get("coalesced", 0))
        span = (self._t_last - self._t0) if self._t0 is not None and self._t_last is not None else 0.0
        out["flood_dropped_per_s"] = out["flood_dropped"] / span if span > 1.0 else 0.0
        return out

    def warnings(self, figures: dict[str, float]) -> list[str]:
        th = self.thresholds
        w = []
        if figures.get("loss_pct", 0.0) > th.loss_pct:
            w.append(f"link loss {figures['loss_pct']:.1f} % > {th.loss_pct:g} %")
        if figures.get("delay_ms", 0.0) > th.delay_ms:
            w.append(f"link delay {figures['delay_ms']:.0f} ms > {th.delay_ms:g} ms")
        if figures.get("jitter_ms", 0.0) > th.jitter_ms:
            w.append(f"link jitter {figures['jitter_ms']:.1f} ms > {th.jitter_ms:g} ms")
        if figures.get("late_pct", 0.0) > th.late_pct:
            w.append(f"late setpoints {figures['late_pct']:.1f} % of control steps > {th.late_pct:g} %")
        if figures.get("flood_dropped_per_s", 0.0) > th.flood_dropped_per_s:
            w.append(f"traffic flood: {figures['flood_dropped_per_s']:.0f} msg/s dropped "
                     f"({figures['flood_dropped']:.0f} in all)")
        return w


__all__ = ["LinkQuality", "LinkThresholds"]
