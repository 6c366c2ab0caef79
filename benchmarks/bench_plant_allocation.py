"""Plant and thrust allocation timing (thesis sections 4.4 and 6.2).

* ``rk4 step``: one :func:`rk4_step` of the CSE1 model (4.2), target <= 8 us.
* ``pinv allocation``: the thesis' ``u = K^-1 B^+ tau`` with clipping (section 6.2.2).
* ``qp allocation``: :class:`QpAllocator` on a mix of commands cycling through interior
  (pseudo-inverse already within the limits), feasible-but-near-the-limits (stage-1 QP) and
  infeasible (stage-2 slack QP) cases, target <= 40 us; the three kinds are also timed alone.

In-situ column (``rk4 step``, ``qp allocation (mix)``): the stage inside the recorded control
steps of a 50-obstacle ``guidance-sim run`` (:mod:`benchmarks.insitu`, as in ``bench_control``).
"""

from __future__ import annotations

import itertools

from benchmarks import insitu
from benchmarks.harness import Case
from guidance_service.allocation import QpAllocator, RectangularAllocator
from guidance_service.models import CSE1_MODEL, VesselState, rk4_step


def _stage(name: str) -> tuple[float, str]:
    f = insitu.figures(50, "sf")
    return f.stages_insitu_us[name], f"recorded steps hot {f.stages_hot_us[name]:,.1f} us"


def cases() -> list[Case]:
    state = VesselState(1.0, 2.0, 0.3, 0.5, 0.05, 0.1)
    tau = (1.2, 0.3, 0.15)
    qp = QpAllocator()
    pinv = RectangularAllocator()
    interior = (0.5, 0.2, 0.1)
    near_limit = (0.0, 4.4, 0.0)  # feasible; pinv outside the polygons -> stage-1 QP
    infeasible = (10.0, 0.5, 0.2)  # stage-2 slack QP
    mix = itertools.cycle([interior, near_limit, infeasible, (1.5, 2.0, 0.5), (-3.0, 1.0, -0.5)])

    return [
        Case(
            "rk4 step",
            lambda: rk4_step(CSE1_MODEL, state, tau, 0.01),
            number=5000,
            target_us=8.0,
            insitu=lambda: _stage("RK4"),
        ),
        Case("pinv allocation", lambda: pinv.allocate(tau), number=5000),
        Case(
            "qp allocation (mix)",
            lambda: qp.allocate(next(mix)),
            number=2000,
            target_us=40.0,
            insitu=lambda: _stage("QP allocation"),
        ),
        Case("qp allocation interior", lambda: qp.allocate(interior), number=2000, target_us=40.0),
        Case("qp allocation stage-1 qp", lambda: qp.allocate(near_limit), number=2000, target_us=40.0),
        Case("qp allocation infeasible", lambda: qp.allocate(infeasible), number=2000, target_us=40.0),
    ]
