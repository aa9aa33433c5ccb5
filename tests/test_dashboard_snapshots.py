"""Layout snapshots (pytest-textual-snapshot) fed deterministic telemetry.

The ReplayHandle hands out prepared snapshots one per refresh and then holds the last one, so
the screen (including the live plots' 30 s history) is the same on every run. Update the SVGs
after an intended layout change with ``pytest tests/test_dashboard_snapshots.py --snapshot-update``
and look at them (tests/__snapshots__/test_dashboard_snapshots/*.svg) before committing.
"""

from __future__ import annotations

from gcs.dashboard.app import DashboardApp
from gcs.dashboard.replay import ReplayHandle, preflight_snapshot, sample_flight

SIZE = (120, 40)


def _settled(handle: ReplayHandle, extra_keys: tuple[str, ...] = ()):
    async def run_before(pilot) -> None:
        while not handle.exhausted:
            await pilot.pause(0.02)
        await pilot.pause(0.1)                     # one more refresh on the final snapshot
        if extra_keys:
            await pilot.press(*extra_keys)
            await pilot.pause(0.1)
    return run_before


def _app(handle: ReplayHandle) -> DashboardApp:
    return DashboardApp(handle, refresh_hz=20.0, controllers=("pi", "pi_eso", "adrc"))


def test_layout_hover_in_wind(snap_compare):
    handle = ReplayHandle(sample_flight(40, dt_s=0.75))
    assert snap_compare(_app(handle), terminal_size=SIZE, run_before=_settled(handle))


def test_layout_preflight_not_ready(snap_compare):
    handle = ReplayHandle([preflight_snapshot()])
    assert snap_compare(_app(handle), terminal_size=SIZE, run_before=_settled(handle))


def test_layout_link_lost(snap_compare):
    handle = ReplayHandle(sample_flight(30, dt_s=0.4, link_lost_after=24))
    assert snap_compare(_app(handle), terminal_size=SIZE, run_before=_settled(handle))


def test_layout_kill_confirmation(snap_compare):
    handle = ReplayHandle(sample_flight(12))
    assert snap_compare(_app(handle), terminal_size=SIZE, run_before=_settled(handle, ("k",)))
    assert ("kill", ()) not in handle.commands     # the modal is showing; nothing was sent
