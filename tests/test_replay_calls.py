"""Every planner call of the daemon loop recorded and replayed (guidance_service/recording/).

* The codec: a :class:`PlannerCall` survives JSON bit for bit; malformed objects raise a
  ``ValueError`` naming the field.
* The daemon's pure loop, driven in process by the fake vessel of ``test_daemon_loop`` with
  traffic that makes it replan and a waypoint budget that makes it call the planner without a
  result (``plan_none``): its ``StepOutput.planner_calls`` are the planner calls it counted, and
  the replay reproduces every one.
* The loop's rule for a replan that adds no waypoint (it keeps the leg it had, and the memory):
  the replay follows it, so the calls after it carry the planner's memory on.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st_

from guidance_service.daemon import loop as dl
from guidance_service.guidance import stepwise
from guidance_service.guidance.calls import PlannerCall
from guidance_service.models.cse1 import VesselState
from guidance_service.params.schema import to_mapping
from guidance_service.recording import planner_calls
from guidance_service.recording.replay import replay_messages
from guidance_service.world import Obstacle, OwnShip, Workspace

from .test_daemon_loop import FakeVessel, mission, params, run

TOPIC = "seaguide/vessels/cse1/planner_calls"
finite = st_.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)


def _config(p: dl.LoopParams) -> str:
    return json.dumps({"guidance": to_mapping(p.guidance), "workspace": to_mapping(p.workspace)})


@given(t=finite, sigma=finite, xs=st_.lists(finite, min_size=13, max_size=13), none=st_.booleans())
def test_a_call_survives_json_bit_for_bit(t, sigma, xs, none):
    call = PlannerCall(
        t, sigma, OwnShip(*xs[:5]), (Obstacle("a/b", *xs[5:9], abs(xs[9])),), ((xs[10], xs[11]),),
        (xs[12], xs[0]), None if none else "risk a/b", None if none else (xs[1], xs[2]),
    )  # fmt: skip
    assert planner_calls.from_json(planner_calls.to_json(call)) == call


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"t_s": None}, "t_s"),
        ({"sigma": "1"}, "sigma"),
        ({"own": [0, 0, 0]}, "own"),
        ({"obstacles": [["x", 0, 0, 0, 0]]}, r"obstacles\[0\]"),
        ({"waypoints": []}, "waypoints"),
        ({"target": [1]}, "target"),
        ({"next_waypoint": [1, True]}, "next_waypoint"),
        ({"replan": 3}, "replan"),
    ],
)
def test_a_malformed_call_names_its_field(change, field):
    good = json.loads(
        planner_calls.to_json(
            PlannerCall(0.0, 0.0, OwnShip(0, 0, 0), (), ((0.0, 0.0),), (1.0, 0.0), None, None)
        )
    )
    with pytest.raises(ValueError, match=field):
        planner_calls.from_json(json.dumps({**good, **change}))
    with pytest.raises(ValueError, match="missing sigma"):
        planner_calls.from_json(json.dumps({k: v for k, v in good.items() if k != "sigma"}))
    with pytest.raises(ValueError, match="t_s must be a finite number"):
        planner_calls.to_json(
            PlannerCall(math.nan, 0.0, OwnShip(0, 0, 0), (), ((0.0, 0.0),), (1.0, 0.0), None, None)
        )


def _loop_calls(p: dl.LoopParams, obstacles, t_end: float) -> tuple[list[PlannerCall], dl.LoopState]:
    v = FakeVessel(VesselState(8.0, 0.0, math.pi, 0.0, 0.0, 0.0))
    st, outs, _ = run(p, v, mission((-8.0, 0.0)), obstacles, t_end=t_end)
    calls = [c for _, o in outs for c in o.planner_calls]
    # through the JSON codec, as a recording holds them
    return [planner_calls.from_json(planner_calls.to_json(c)) for c in calls], st


def test_the_loops_calls_with_replans_and_plan_none_replay_exactly():
    ghost = Obstacle("late", -3.0, 0.0, 0.1, 0.0, 1.5)  # appears at t = 20 s, head-on

    def obstacles(t):
        crossing = Obstacle("x", 0.0, 6.0, 0.0, -0.1, 1.5).predicted(t)
        return (crossing, ghost.predicted(t - 20.0)) if t >= 20.0 else (crossing,)

    p = params("position")
    p = replace(p, guidance=replace(p.guidance, max_waypoints=9))  # then the planner adds nothing
    calls, st = _loop_calls(p, obstacles, 120.0)
    assert len(calls) == st.stats.planner.count
    replans = [c for c in calls if c.replan is not None]
    nones = [c for c in calls if c.next_waypoint is None and c.replan is None]
    assert replans and nones, (len(replans), len(nones))
    res = replay_messages(_config(p), [(TOPIC, c) for c in calls])
    assert len(res.decisions) == len(calls) == res.reproduced
    assert res.fresh_starts == 1 and res.max_deviation_m == 0.0
    # the comparison can fail: another planner decides otherwise
    other = replace(p, guidance=replace(p.guidance, method="nf"))
    assert replay_messages(_config(other), [(TOPIC, c) for c in calls]).reproduced < len(calls)


def test_after_a_replan_that_adds_nothing_the_replay_keeps_the_leg_and_its_memory():
    p = params("position")
    gp, ws = p.guidance, Workspace()
    obs = (Obstacle("ho", -4.0, 0.2, 0.1, 0.0, 1.5),)
    own = OwnShip(8.0, 0.0, math.pi)
    g = stepwise.start((8.0, 0.0), (-8.0, 0.0))
    calls = []
    for k in range(3):  # three regular plans, as the loop makes them
        g2 = stepwise.plan_next(g, gp, ws, 2.0 * k, own, float(max(k - 1, 0)), obs)
        calls.append(
            PlannerCall(
                2.0 * k, float(max(k - 1, 0)), own, obs, g.waypoints, g.target, None, g2.waypoints[-1]
            )
        )
        g = g2
    # a replan whose call added nothing: the loop keeps g; then a regular plan from g
    cut = dl.truncate_future_leg(g, g.target)
    calls.append(PlannerCall(5.0, 1.5, own, obs, cut.waypoints, cut.target, "risk ho", None))
    g4 = stepwise.plan_next(g, gp, ws, 6.0, own, 2.0, obs)
    calls.append(PlannerCall(6.0, 2.0, own, obs, g.waypoints, g.target, None, g4.waypoints[-1]))
    res = replay_messages(_config(p), [(TOPIC, c) for c in calls])
    # the replan is judged on its own outcome (the recorded "none" is not what the planner gives
    # here), every other call is reproduced, and the last one from the kept leg and memory
    assert [d.deviation_m == 0.0 for d in res.decisions] == [True, True, True, False, True]
    assert res.fresh_starts == 1
    # had the replay kept the truncated leg, the last call would not have been carried on
    as_plan = [*calls[:3], replace(calls[3], replan=None), calls[4]]
    assert replay_messages(_config(p), [(TOPIC, c) for c in as_plan]).fresh_starts == 2
