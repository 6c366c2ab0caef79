"""The path stages of one planning step, alone: the Bézier QP segment, the path append, the
arrival-time derivatives (inputs of ``bench_planning``'s breakdown, nf and sf, 50 obstacles).

Stage budgets that got the whole step under issue 3's 250 us (no issue target of their own, so
none is shown): QP segment (``plan_segment`` with a previous segment) ~25 us, path append
(``Path.append``) ~4 us. The QP segment is also split into its parts:
the QP set-up, the solve (daqp called directly, ``paths.optimal``), the bare ``daqp.solve`` call
(the floor of the solve) and, for comparison, the same QP through ``qpsolvers.solve_problem``
(the former path: its per-call checks and conversions). ``remaining_time_s`` evaluates
``Path.first_derivative`` 8 times.
"""

from __future__ import annotations

import math

import daqp
import numpy as np
import qpsolvers

from benchmarks.bench_planning import _START, _TARGET, _WS, _scene
from benchmarks.harness import Case
from guidance_service.guidance import stepwise
from guidance_service.guidance.stepwise import GuidanceParams
from guidance_service.paths.optimal import build_segment_qp, solve_segment_qp
from guidance_service.paths.path import plan_segment
from guidance_service.world import OwnShip


def _cases(method: str, n: int) -> list[Case]:
    params = GuidanceParams(method=method)
    own = OwnShip(_START[0], _START[1], math.pi, -0.2, 0.0)
    obstacles = _scene(n)
    first = stepwise.plan_next(stepwise.start(_START, _TARGET), params, _WS, 0.0, own, 0.0, obstacles)
    second = stepwise.plan_next(first, params, _WS, 0.0, own, 0.2, obstacles)
    path, nxt_path = first.path, second.path
    assert path is not None and nxt_path is not None
    prev, start, end, pp = path.segments[-1], path.end_point, nxt_path.end_point, params.path
    seg = plan_segment(prev, start, end, pp)
    assert seg.used_qp, seg.fallback_reason
    qp = build_segment_qp(prev.points, start, end, pp)
    pr = qp.problem
    lower, sense = np.full(pr.G.shape[0], -1e30), np.zeros(pr.G.shape[0], dtype=np.intc)
    derivative = path.first_derivative
    sigmas = [0.2 + (i + 0.5) * 0.1 for i in range(8)]
    tag = f"{method} {n}"
    return [
        Case(f"{tag}: QP segment (plan_segment)", lambda: plan_segment(prev, start, end, pp), 3000, 15),
        Case(
            f"{tag}: QP set-up (build_segment_qp)",
            lambda: build_segment_qp(prev.points, start, end, pp),
            3000,
        ),
        Case(f"{tag}: QP solve (solve_segment_qp)", lambda: solve_segment_qp(qp, pp), 3000),
        Case(f"{tag}: bare daqp.solve", lambda: daqp.solve(pr.P, pr.q, pr.G, pr.h, lower, sense), 3000),
        Case(
            f"{tag}: qpsolvers.solve_problem (former path)",
            lambda: qpsolvers.solve_problem(qp.problem, solver=pp.qp_solver),
            3000,
        ),
        Case(f"{tag}: path append", lambda: path.append(seg), 5000, 15),
        Case(f"{tag}: Path.first_derivative x 8", lambda: [derivative(s) for s in sigmas], 5000),
    ]


def cases() -> list[Case]:
    return [*_cases("nf", 50), *_cases("sf", 50)]
