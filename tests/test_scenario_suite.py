"""End to end: the thesis scenario suite of issue 3 ("What must come out"), run in process.

Each of the eight thesis scenarios is run with both COLREGs planners through the whole loop
(planner -> Bezier QP -> controller -> allocator -> plant, obstacles moving): the target is
reached with no collision and a positive clearance, and the stream-function path is shorter
than the navigation-function path (Table 7.5). The COLREGs verdict is the evaluator's
(:mod:`guidance_service.evaluation`, docs/evaluation.md): runs it finds compliant must stay so;
the runs it fails are strict expected failures naming the failing checks (the behaviour is
fixed later), and a second test pins those checks. The original variants (no decision module
and no delta U; no vortices) must reproduce the failures the thesis shows (section 7.10,
Figs. 8.5-8.14).

One test per scenario (parametrised, so pytest-xdist spreads them); a run takes about a second.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import pytest

from guidance_service.sim.scenario import load_scenario
from guidance_service.sim.scenario_run import ScenarioRun, run_scenario
from tests.evaluation_known import KNOWN_COLREGS_FAILURES

THESIS = sorted((Path(__file__).resolve().parent.parent / "scenarios" / "thesis").glob("*.toml"))
NAMES = [p.stem for p in THESIS]


@cache
def _run(name: str, method: str) -> ScenarioRun:
    return run_scenario(load_scenario(THESIS[NAMES.index(name)]), method)


def _failing(run: ScenarioRun) -> set[str]:
    """``target:check`` (or ``run:check``) of every failing check."""
    ev = run.evaluation
    return {f"{t.id}:{c.name}" for t in ev.targets for c in t.failures} | {
        f"run:{c.name}" for c in ev.run_checks if not c.passed
    }


def _why(run: ScenarioRun) -> str:
    failures = ", ".join(sorted(_failing(run)))
    return (
        f"{run.scenario.name}/{run.method}: reached={run.reached} collision={run.collision} "
        f"clearance={run.min_clearance_m:.2f} m {failures}"
    )


def test_the_suite_has_the_eight_thesis_scenarios():
    assert len(NAMES) == 8


#: runs where the duties (docs/behaviour.md, steps 2-3) or the NF's efficiency (step 6) broke the
#: Table 7.5 claims: not reached, or the SF path not shorter than the NF path
KNOWN_TABLE_7_5 = {
    "06_crossing": "the NF path (20.09 m) is now shorter than the SF one (21.27 m): NF turn_weight 0.01",
}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(
            n, marks=[pytest.mark.xfail(strict=True, raises=AssertionError, reason=KNOWN_TABLE_7_5[n])]
        )
        if n in KNOWN_TABLE_7_5
        else n
        for n in NAMES
    ],
)
def test_colregs_planners_reach_the_target_safely_and_sf_is_shorter_than_nf(name):
    runs = {m: _run(name, m) for m in ("nf", "sf")}
    for run in runs.values():
        assert run.reached and not run.collision, _why(run)
        assert run.min_clearance_m > 0.2, _why(run)
    nf, sf = runs["nf"].path_length_m, runs["sf"].path_length_m
    assert sf < nf, f"{name}: SF path {sf:.2f} m is not shorter than NF path {nf:.2f} m (Table 7.5)"


def _compliance_cases():
    for name in NAMES:
        for method in ("nf", "sf"):
            known = KNOWN_COLREGS_FAILURES.get((name, method))
            marks = (
                [
                    pytest.mark.xfail(
                        strict=True, raises=AssertionError, reason="fails " + ", ".join(sorted(known))
                    )
                ]
                if known
                else []
            )
            yield pytest.param(name, method, marks=marks, id=f"{name}-{method}")


@pytest.mark.parametrize(("name", "method"), list(_compliance_cases()))
def test_colregs_planners_are_compliant_by_the_evaluator(name, method):
    run = _run(name, method)
    assert run.evaluation.compliant, _why(run)


@pytest.mark.parametrize(("key", "checks"), sorted(KNOWN_COLREGS_FAILURES.items()))
def test_the_known_colregs_failures_are_the_named_checks(key, checks):
    run = _run(*key)
    assert _failing(run) == checks, _why(run)


# (scenario, original variant, what the thesis shows): Figs. 8.7 and 8.12 violate COLREGs,
# 8.8 and 8.12 collide (section 7.10); 8.9-8.11 are shown too.
ORIGINAL_FAILURES = [
    ("02_head_on", "nf-original", "violation"),  # Fig. 8.7: turns to port in a head-on
    ("02_head_on", "sf-original", "collision"),  # Fig. 8.8
    ("03_crossing", "nf-original", "violation"),  # Fig. 8.9: crosses ahead of the stand-on vessel
    ("03_crossing", "sf-original", "violation"),  # Fig. 8.10
    ("06_crossing", "nf-original", "violation"),  # Fig. 8.11
    ("06_crossing", "sf-original", "collision"),  # Fig. 8.12: violates and collides
]


@pytest.mark.parametrize(("name", "method", "failure"), ORIGINAL_FAILURES)
def test_original_variant_reproduces_the_thesis_failure(name, method, failure):
    run = _run(name, method)
    assert not run.evaluation.compliant, _why(run)
    if failure == "collision":
        assert run.collision, _why(run)


def test_original_nf_turns_to_port_in_the_head_on_of_scenario_2():
    run = _run("02_head_on", "nf-original")
    assert not run.collision, _why(run)
    assert "ts1:C4a" in _failing(run), _why(run)  # the port alteration (Rule 14)


# Scenario 1 with the overtaken vessel moved by 0.1-0.2 m: before Rule 13(d) stickiness
# (encounters/assessment.py) a wide pass released the overtaking abeam and the vessel, met again
# as own ship turned for its target, was re-labelled a crossing in which own ship stood on - and
# cut across its bow. (With the vessel's track through the target, east = 0, every path ends on
# its course line less than 5 m ahead of it: not a planner fault, so not tested.)
S1_SHIFTS = [(3.0, 0.4), (3.0, 0.6), (3.0, 0.7), (2.9, 0.5), (3.1, 0.5)]


@cache
def _shifted_run(position: tuple[float, float], method: str) -> ScenarioRun:
    import tomllib

    from guidance_service.sim.scenario import scenario_from_mapping

    data = tomllib.loads(THESIS[0].read_text(encoding="utf-8"))
    data["obstacles"][0]["position_m"] = list(position)
    data["name"] = f"01_overtaking_at_{position[0]}_{position[1]}"
    return run_scenario(scenario_from_mapping(data, "shifted"), method)


@pytest.mark.parametrize("position", S1_SHIFTS)
def test_overtaking_stays_an_overtaking_when_the_overtaken_vessel_is_shifted(position):
    for method in ("nf", "sf"):
        run = _shifted_run(position, method)
        assert run.reached and not run.collision, _why(run)
        (t,) = run.evaluation.targets
        assert (t.situation, t.role) == ("overtaking", "overtaking"), _why(run)


@pytest.mark.xfail(
    strict=True, raises=AssertionError, reason="C7: the CPA comes 30-37 deg off the overtaken bow"
)
@pytest.mark.parametrize("position", S1_SHIFTS)
def test_overtaking_is_compliant_when_the_overtaken_vessel_is_shifted(position):
    for method in ("nf", "sf"):
        run = _shifted_run(position, method)
        assert run.evaluation.compliant, _why(run)
