"""Golden decision corpus: every planner call of the thesis and challenge runs, replayed.

The corpus (``tests/data/golden/*.json.gz``) was recorded by ``python -m tests.golden.record``
from the planners before their refactoring into one implementation each; every recorded call is
replayed through the production planner and must give the same decision: the same waypoint,
``reached``, ``stuck``, candidate count and notes exactly, the cost within rtol 1e-9.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import math
from pathlib import Path

import pytest

from guidance_service.planners import navigation_function as nf
from guidance_service.planners import stream_function as sf
from guidance_service.planners.base import Variant
from tests.golden.codec import decode_input, decode_params, decode_step

DATA = Path(__file__).parent / "data" / "golden"
FILES = sorted(DATA.glob("*.json.gz"))
STEP = {"nf": nf.step, "sf": sf.step}


def test_corpus_is_complete() -> None:
    # 8 thesis + 4 challenge scenarios, 4 methods each, every run with planner calls
    assert len(FILES) == 48
    sizes = sum(f.stat().st_size for f in FILES)
    assert sizes < 2_000_000


@pytest.mark.parametrize("path", FILES, ids=[f.name.removesuffix(".json.gz") for f in FILES])
def test_replay_identical(path: Path) -> None:
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        doc = json.load(fh)
    params = [decode_params(p) for p in doc["params"]]
    assert doc["calls"], "a run without planner calls"
    for n, call in enumerate(doc["calls"]):
        inp = decode_input(call["input"])
        want = decode_step(call["step"])
        got = STEP[call["planner"]](inp, params[call["params"]], Variant(call["variant"]))
        where = f"{path.name} call {n}"
        assert tuple(map(float, got.next_waypoint)) == want.next_waypoint, where
        assert bool(got.reached) == want.reached, where
        assert bool(got.stuck) == want.stuck, where
        assert int(got.candidates) == want.candidates, where
        assert got.notes == want.notes, where
        if math.isinf(want.cost):
            assert got.cost == want.cost, where
        else:
            assert math.isclose(got.cost, want.cost, rel_tol=1e-9, abs_tol=0.0), where


COLREGS_FILES = [f for f in FILES if not f.name.removesuffix(".json.gz").endswith("-original")]


@pytest.mark.parametrize("path", COLREGS_FILES, ids=[f.name.removesuffix(".json.gz") for f in COLREGS_FILES])
def test_replay_identical_with_encounters_by_id(path: Path) -> None:
    """The same calls with the obstacles as ``Obstacle`` objects and no ``encounter_index`` (the
    encounters looked up by id, as a caller without the indexed assessment passes them): the
    rules run through the same kernel, so the decisions are the recorded ones."""
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        doc = json.load(fh)
    params = [decode_params(p) for p in doc["params"]]
    by_id = 0
    for n, call in enumerate(doc["calls"]):
        inp = decode_input(call["input"])
        if not inp.encounters:
            continue
        inp = dataclasses.replace(inp, obstacles=tuple(inp.obstacles), encounter_index=())
        by_id += 1
        want = decode_step(call["step"])
        got = STEP[call["planner"]](inp, params[call["params"]], Variant(call["variant"]))
        where = f"{path.name} call {n}"
        assert tuple(map(float, got.next_waypoint)) == want.next_waypoint, where
        assert (bool(got.reached), bool(got.stuck), int(got.candidates)) == (
            want.reached,
            want.stuck,
            want.candidates,
        )
        assert got.notes == want.notes, where
    assert by_id or path.name.startswith("parked_on_track"), "no call with encounters"
