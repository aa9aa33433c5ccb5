"""Polls against a deadline, for the real-time tests: wait for the condition, never for a fixed time.

A fixed sleep is either too short on a loaded machine (a flaky failure) or longer than needed
everywhere else. These return as soon as the condition holds and give up at the deadline; the caller
asserts on the result, so a timeout fails with the caller's message.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable


def wait_until(predicate: Callable[[], object], timeout_s: float, interval_s: float = 0.005) -> bool:
    """Poll ``predicate`` until it is true (→ True) or ``timeout_s`` has passed (→ its last value, falsy)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return bool(predicate())
        time.sleep(interval_s)
    return True


async def async_wait_until(predicate: Callable[[], object], timeout_s: float, interval_s: float = 0.02) -> bool:
    """:func:`wait_until` for asyncio code (yields to the event loop between polls)."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return bool(predicate())
        await asyncio.sleep(interval_s)
    return True


async def pilot_wait_until(pilot, predicate: Callable[[], object], timeout_s: float = 5.0,
                           interval_s: float = 0.02) -> bool:
    """:func:`wait_until` for a Textual ``Pilot``: pauses (the app processes messages) between polls."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return bool(predicate())
        await pilot.pause(interval_s)
    return True
