"""The planner registry: names, parameters through GuidanceParams, the fallback chain."""

from __future__ import annotations

import math

import pytest

from guidance_service.guidance import stepwise
from guidance_service.guidance.stepwise import METHODS, GuidanceParams
from guidance_service.params import ParamError, from_mapping
from guidance_service.planners import navigation_function as nf
from guidance_service.planners import registry
from guidance_service.planners import stream_function as sf
from guidance_service.planners.base import PlannerInput, PlannerStep, Variant
from guidance_service.world import Obstacle, OwnShip, Workspace

WS = Workspace()
START, TARGET = (8.0, 0.0), (-8.0, 0.0)
OWN = OwnShip(8.0, 0.0, math.pi, -0.2, 0.0)


def test_the_thesis_methods_and_straight_are_registered_in_order():
    assert registry.methods() == METHODS == ("nf", "sf", "nf-original", "sf-original")
    assert registry.names() == (*METHODS, "straight")
    assert registry.table_columns() == (("nf", "NF"), ("sf", "SF"))
    assert registry.params_keys() == ("nf", "sf")


@pytest.mark.parametrize(
    ("name", "params_type", "key", "variant"),
    [
        ("nf", nf.NavigationFunctionParams, "nf", Variant.COLREGS),
        ("nf-original", nf.NavigationFunctionParams, "nf", Variant.ORIGINAL),
        ("sf", sf.StreamFunctionParams, "sf", Variant.COLREGS),
        ("sf-original", sf.StreamFunctionParams, "sf", Variant.ORIGINAL),
    ],
)
def test_a_registered_method_is_its_module_step_with_its_variant(name, params_type, key, variant):
    entry = registry.get(name)
    g = GuidanceParams(method=name)
    assert entry.params_type is params_type and g.planner is entry
    assert g.planner_params is getattr(g, key)
    obstacles = (Obstacle("o", 0.0, 0.5, 0.0, 0.1, 1.0),)
    inp = PlannerInput(WS, OWN, START, TARGET, obstacles, step_dt_s=5.0)
    module = nf if key == "nf" else sf
    assert entry.step(inp, g.planner_params) == module.step(inp, g.planner_params, variant)


def test_unknown_names_are_param_errors_naming_the_key_and_the_choices():
    with pytest.raises(ParamError, match=r"guidance.method: unknown planner 'astar'; choices: nf, sf"):
        registry.get("astar")
    with pytest.raises(ParamError, match=r"guidance\.fallback\[1\].*one of nf, sf, nf-original"):
        from_mapping(GuidanceParams, {"fallback": ["nf", "astar"]}, "guidance")
    with pytest.raises(ParamError, match=r"^fallback\[0\]: unknown planner 'x'"):
        GuidanceParams(fallback=("x",)).validate()


def test_default_fallback_chains_are_data_per_method():
    assert GuidanceParams(method="nf").fallback_chain == ("sf", "straight")
    assert GuidanceParams(method="sf").fallback_chain == ("nf", "straight")
    assert GuidanceParams(method="nf-original").fallback_chain == ("sf-original", "straight")
    assert GuidanceParams(method="sf-original").fallback_chain == ("nf-original", "straight")
    assert GuidanceParams(method="sf", fallback=()).fallback_chain == ()
    g = from_mapping(GuidanceParams, {"method": "nf", "fallback": ["straight"]}, "guidance")
    assert g.fallback_chain == ("straight",)


def _stuck(inp, params, variant=Variant.COLREGS):
    return PlannerStep(inp.current_waypoint, False, 1.0, 0, stuck=True)


def test_configured_chain_replaces_the_default(monkeypatch):
    monkeypatch.setattr(sf, "step", _stuck)
    calls = []

    def nf_step(inp, params, variant=Variant.COLREGS):
        calls.append(variant)
        return PlannerStep((7.0, 0.0), False, 0.5, 3)

    monkeypatch.setattr(nf, "step", nf_step)
    # default chain of sf: nf first
    g = stepwise.plan_next(stepwise.start(START, TARGET), GuidanceParams(method="sf"), WS, 0.0, OWN, 0.0, ())
    assert calls == [Variant.COLREGS] and g.waypoints[-1] == (7.0, 0.0)
    assert g.last_event.stuck_fallback == "sf stuck: took the nf step" and g.stuck_fallbacks == 1
    # straight only: nf never asked, the waypoint n_r cells towards the target, the record of sf kept
    calls.clear()
    p = GuidanceParams(method="sf", fallback=("straight",))
    g = stepwise.plan_next(stepwise.start(START, TARGET), p, WS, 0.0, OWN, 0.0, ())
    assert calls == [] and g.waypoints[-1] == pytest.approx((7.0, 0.0))
    assert g.last_event.stuck_fallback == "sf stuck: straight step towards the target"
    assert (g.last_event.step.cost, g.last_event.step.candidates) == (1.0, 0)
    # no fallback: the stuck step is kept (nothing to plan), still counted
    p = GuidanceParams(method="sf", fallback=())
    g = stepwise.plan_next(stepwise.start(START, TARGET), p, WS, 0.0, OWN, 0.0, ())
    assert g.path is None and g.stuck_fallbacks == 1 and calls == []


def test_original_methods_fall_back_to_the_other_original(monkeypatch):
    monkeypatch.setattr(nf, "step", _stuck)
    seen = []

    def sf_step(inp, params, variant=Variant.COLREGS):
        seen.append(variant)
        return PlannerStep((7.0, 0.0), False, 0.5, 3)

    monkeypatch.setattr(sf, "step", sf_step)
    p = GuidanceParams(method="nf-original")
    g = stepwise.plan_next(stepwise.start(START, TARGET), p, WS, 0.0, OWN, 0.0, ())
    assert seen == [Variant.ORIGINAL] and g.last_event.stuck_fallback == "nf stuck: took the sf step"
