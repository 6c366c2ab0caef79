"""Shared test configuration.

Hypothesis runs derandomised (the same examples every run, so CI is reproducible) and with no
per-example deadline (a loaded 2-core CI machine must not turn slowness into failures).

The planner kernels are compiled (or loaded from numba's on-disk cache) once at start-up, so a
daemon that a test starts as a subprocess loads them instead of compiling them while the test
waits for it.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "seaguide",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "seaguide"))


def pytest_configure(config) -> None:
    from guidance_service import planners

    planners.warm_up()
