"""Waiting for a condition in tests that talk to live servers: generous timeouts (a loaded CI machine is slow, not
wrong); nothing asserts on how long the wait took."""

from __future__ import annotations

import time


def wait_for(cond, what: str, wait: float = 30.0):  # noqa: ANN001, ANN201
    """Poll ``cond()`` every 10 ms until it is truthy (returned) or ``wait`` seconds pass (AssertionError naming
    ``what``)."""
    end = time.monotonic() + wait
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")
