"""The column form of the obstacles equals the object form, and assess_indexed equals assess."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.encounters.assessment import assess, assess_indexed
from guidance_service.world import Obstacle, OwnShip
from guidance_service.world.obstacles import ObstacleArrays

num = st.floats(-50, 50, allow_nan=False)
obstacle = st.builds(Obstacle, st.text("abc", min_size=1, max_size=3), num, num, num, num, st.floats(0, 5))


def _unique(obs):
    seen, out = set(), []
    for o in obs:
        if o.id not in seen:
            seen.add(o.id)
            out.append(o)
    return tuple(out)


@given(st.lists(obstacle, max_size=30), st.floats(0, 60))
def test_predicted_columns_equal_predicted_objects(obs, dt):
    arr = ObstacleArrays.of(obs)
    assert list(arr) == list(obs) and len(arr) == len(obs)
    moved = arr.predicted(dt)
    assert list(moved) == [o.predicted(dt) for o in obs]
    assert list(ObstacleArrays.predicted_from(obs, dt)) == [o.predicted(dt) for o in obs]


def test_table_is_read_only_and_input_is_validated():
    arr = ObstacleArrays.of((Obstacle("a", 1.0, 2.0, 0.1, 0.0, 1.5),))
    with pytest.raises(ValueError):
        arr.values[0, 0] = 3.0
    with pytest.raises(ValueError, match="non-finite"):
        ObstacleArrays(("a",), np.array([[math.nan, 0.0, 0.0, 0.0, 1.0]]))
    with pytest.raises(ValueError, match="radius"):
        ObstacleArrays(("a",), np.array([[0.0, 0.0, 0.0, 0.0, -1.0]]))
    with pytest.raises(ValueError, match="shape"):
        ObstacleArrays(("a", "b"), np.zeros((1, 5)))


@given(st.lists(obstacle, max_size=25))
def test_assess_indexed_returns_the_encounters_of_assess_and_their_positions(obs):
    obs = _unique(obs)
    own = OwnShip(0.0, 0.0, 0.3, 0.18, 0.05)
    encounters, positions = assess_indexed(own, obs)
    assert encounters == assess(own, obs)
    assert [obs[k].id for k in positions] == [e.obstacle_id for e in encounters]
    # the column form gives the same answer
    assert assess_indexed(own, ObstacleArrays.of(obs)) == (encounters, positions)


def _ring(n: int, r: float) -> list[Obstacle]:
    """n obstacles on and around the assessment range ``r`` of own ship at (1, -2): exactly on the
    circle, one ulp inside and outside it, on the box corners and beyond (every prune test)."""
    out = []
    for k in range(n):
        a = 2.0 * math.pi * k / n
        rr = (r, math.nextafter(r, 0.0), math.nextafter(r, 99.0), r * math.sqrt(2.0), 0.5 * r, 2.0 * r)[k % 6]
        out.append(
            Obstacle(f"o{k}", 1.0 + rr * math.cos(a), -2.0 + rr * math.sin(a), 0.1 * math.sin(a), 0.1, 0.5)
        )
    out.append(Obstacle("edge", 1.0 + r, -2.0, -0.1, 0.0, 0.5))
    out.append(Obstacle("edge2", 1.0, math.nextafter(-2.0 - r, -99.0), 0.0, 0.1, 3.0))
    return out


@pytest.mark.parametrize("n", [5, 40, 95, 96, 97, 300])
def test_assess_indexed_on_columns_equals_assess_on_objects_for_few_and_many(n):
    """Few obstacles are pruned by range on plain floats, many with numpy; objects in a tuple, a
    list or an iterator: the answers are the same."""
    from guidance_service.encounters.params import EncounterParams

    params = EncounterParams()
    obs = tuple(_ring(n, params.assessment_range_m))
    own = OwnShip(1.0, -2.0, 2.0, -0.15, 0.05)
    first = assess(own, obs, params)
    previous = {e.obstacle_id: e for e in first}
    for prev in (None, previous):
        encounters, positions = assess_indexed(own, ObstacleArrays.of(obs), params, prev)
        assert encounters == assess(own, obs, params, prev)
        assert positions == tuple(k for k, o in enumerate(obs) if o.id in {e.obstacle_id for e in encounters})
        assert encounters == assess(own, list(obs), params, prev) == assess(own, iter(obs), params, prev)


@pytest.mark.parametrize("n", [3, 200])
def test_duplicate_ids_raise_the_same_error_for_few_and_many(n):
    obs = [Obstacle(f"o{k % (n - 1)}", 0.01 * k, 0.0, 0.1, 0.0, 0.5) for k in range(n)]
    own = OwnShip(0.0, 0.0, 0.0, 0.1, 0.0)
    for form in (tuple(obs), ObstacleArrays.of(obs)):
        with pytest.raises(ValueError, match="duplicate obstacle id 'o0'"):
            assess_indexed(own, form)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.parametrize("n", [3, 12, 13, 50])
def test_predicted_from_names_the_first_obstacle_whose_prediction_overflows(n):
    obs = [Obstacle(f"o{k}", float(k), -1.0, 0.1, 0.0, 0.5) for k in range(n)]
    obs[n // 2] = Obstacle("fast", 1e308, 0.0, 1e307, 0.0, 0.5)
    obs[-1] = Obstacle("faster", 0.0, 1e308, 0.0, 1e307, 0.5)
    with pytest.raises(ValueError, match="obstacle 'fast': non-finite"):
        ObstacleArrays.predicted_from(obs, 100.0)
    with pytest.raises(ValueError, match="obstacle 'fast': non-finite"):
        ObstacleArrays.of(obs).predicted(100.0)
    # big but finite positions (their sum overflows) are accepted
    big = [Obstacle(f"b{k}", 1e308, 0.0, 0.0, 0.0, 0.5) for k in range(n)]
    assert list(ObstacleArrays.predicted_from(big, 10.0)) == big


@pytest.mark.parametrize("n", [4, 40])
def test_predicted_from_reads_int_fields_like_floats(n):
    obs = [Obstacle(f"o{k}", k, -k, 1, 0, 2) for k in range(n)]
    got = ObstacleArrays.predicted_from(obs, 2.5)
    assert got.values.dtype == np.float64 and got.values.flags.c_contiguous and not got.values.flags.writeable
    assert list(got) == [o.predicted(2.5) for o in obs]
    assert got.values.tolist() == [[k + 2.5, -k, 1.0, 0.0, 2.0] for k in range(n)]
