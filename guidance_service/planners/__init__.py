"""Stepwise waypoint planners of thesis chapter 5 (navigation function, stream function).

The candidate x obstacle math of the planners runs in numba-compiled kernels (private
``_*_kernels`` modules). They compile on first use, or load numba's on-disk cache (next to the
sources, or in ``NUMBA_CACHE_DIR``); :func:`warm_up` does that up front so that a daemon's first
planning step is not seconds late.
"""

from __future__ import annotations


def warm_up() -> None:
    """Compile, or load from numba's cache, every planner kernel (call once at start-up)."""
    from guidance_service.planners import _nf_kernels, _sf_kernels

    _nf_kernels.warm_up()
    _sf_kernels.warm_up()
