"""The dashboard's view model: telemetry and track messages -> JSON-able views (pure, no Zenoh)."""

from __future__ import annotations

import json
import math
from math import comb

import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.dashboard.view_model import (
    RISK_COLORS,
    DashboardModel,
    DashboardParams,
    bezier_polyline,
    encounter_label,
    enum_label,
    follow_box,
    parse_vessel_key,
    risk_level,
    staleness,
)
from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.models.cse1 import VesselState
from guidance_service.params.schema import ParamError
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path
from guidance_service.wire import telemetry as tm
from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.codec import encode_message, encode_message_json, encode_track, track_from_obstacle
from guidance_service.wire.track_pb2 import TimeBase
from guidance_service.world import Obstacle

PROTO = "application/protobuf"


def _state(vid: str = "cse1", t: float = 1.0, n: float = 1.0, e: float = 2.0, **kw) -> pb.VesselState:
    st_ = VesselState(n, e, math.pi / 2, kw.pop("u", 0.3), kw.pop("v", 0.4), 0.0)
    return tm.state_message(
        vid,
        t,
        st_,
        guidance_mode="following",
        autopilot_custom_mode=15,
        armed=True,
        setpoint_mode="position",
        path_parameter=0.25,
        segment_index=2,
        **kw,
    )


def _plan(vid: str = "cse1", t: float = 1.0) -> pb.Plan:
    wps = ((0.0, 0.0), (4.0, 0.0), (8.0, 3.0))
    path, _ = Path.from_waypoints(wps, PathParams(method="pragmatic"))
    return tm.plan_message(
        vid, t, GuidanceState(target=(12.0, 3.0), waypoints=wps, path=path), planner="sf", sigma=1.5
    )


def _encounter(oid: str, *, risk: bool = True, tcpa: float = 30.0, situation=Situation.HEAD_ON, dist=10.0):
    role = Role.GIVE_WAY if risk else Role.NONE
    rule = "Rule 14" if risk else ""
    return Encounter(oid, situation, role, rule, Side.AHEAD, dist, 0.0, 0.0, math.pi, 1.25, tcpa, risk)


def _track(
    oid: str = "ts1", n: float = -6.0, e: float = 0.0, vn: float = 0.1, ve: float = 0.0, r: float = 1.5
):
    return track_from_obstacle(
        Obstacle(oid, n, e, vn, ve, r), timestamp_s=1.0, source="sil", time_base=TimeBase.TIME_BASE_SIMULATION
    )


def _vessel(view: dict, vid: str = "cse1") -> dict:
    return next(v for v in view["vessels"] if v["id"] == vid)


# --------------------------------------------------------------------------- state and panel


def test_state_message_becomes_pose_modes_and_panel_fields():
    m = DashboardModel()
    assert m.ingest_message(_state(), now_s=10.0)
    v = _vessel(m.view(10.0))
    assert v["pose"]["north_m"] == 1.0 and v["pose"]["east_m"] == 2.0
    assert v["pose"]["heading_deg"] == 90.0
    assert v["pose"]["sog_mps"] == pytest.approx(0.5)  # |R(psi) nu| of (0.3, 0.4), eq. (4.5)
    p = v["panel"]
    assert (p["mode"], p["autopilot"], p["armed"], p["setpoint_mode"]) == (
        "following",
        "guided",
        True,
        "position",
    )
    assert p["speed_mps"] == pytest.approx(0.5)
    assert (p["segment_index"], p["path_parameter"]) == (2, 0.25)
    assert v["status"] == "live" and v["age_s"] == 0.0 and v["t_s"] == 1.0


def test_raw_protobuf_and_json_samples_are_decoded_by_key():
    m = DashboardModel()
    assert m.ingest(
        "seaguide/vessels/cse1/state", encode_message(_state()), f"{PROTO};seaguide.v1.VesselState", 1.0
    )
    assert m.ingest(
        "seaguide/vessels/cse2/state", encode_message_json(_state("cse2")), "application/json", 1.0
    )
    assert m.ingest("seaguide/tracks/sil/ts1", encode_track(_track()), PROTO, 1.0)
    view = m.view(1.0)
    assert [v["id"] for v in view["vessels"]] == ["cse1", "cse2"]
    assert [t["key"] for t in view["tracks"]] == ["sil/ts1"]
    assert view["received"] == {"state": 2, "plan": 0, "encounters": 0, "health": 0, "track": 1}
    assert view["rejected"] == {}


@pytest.mark.parametrize(
    ("key", "payload", "encoding", "reason"),
    [
        ("seaguide/vessels/cse1/state", b"\xff\xff\xff", PROTO, "protobuf"),
        ("seaguide/vessels/cse1/state", b"{}", "text/plain", "encoding"),
        ("seaguide/vessels/cse1/bogus", b"", PROTO, "bad_key"),
        ("seaguide/vessels/cse1/status", b"", PROTO, "bad_key"),
        ("seaguide/vessels/cse1/deep/state", b"", PROTO, "bad_key"),
        ("elsewhere/cse1/state", b"", PROTO, "bad_key"),
        ("seaguide/vessels/other/state", "STATE", PROTO, "key_mismatch"),
        ("seaguide/tracks/sil/ts9", "TRACK", PROTO, "key_mismatch"),
        ("seaguide/tracks/sil", "TRACK", PROTO, "bad_key"),
    ],
)
def test_unusable_samples_are_counted_by_reason_not_raised(key, payload, encoding, reason):
    payload = {"STATE": encode_message(_state("cse1")), "TRACK": encode_track(_track("ts1"))}.get(
        payload, payload
    )
    m = DashboardModel()
    assert not m.ingest(key, payload, encoding, 1.0)
    assert m.rejected == {reason: 1}
    assert m.view(1.0)["vessels"] == [] and m.view(1.0)["tracks"] == []


def test_message_without_vessel_id_or_of_another_type_is_a_value_error():
    m = DashboardModel()
    with pytest.raises(ValueError, match="vessel_id"):
        m.ingest_message(pb.VesselState(), 1.0)
    with pytest.raises(ValueError, match="not a vessel telemetry"):
        m.ingest_message(pb.Status(vessel_id="cse1"), 1.0)
    with pytest.raises(ValueError, match="finite"):
        m.ingest_message(_state(), math.nan)


# --------------------------------------------------------------------------- staleness


def test_vessel_is_live_then_stale_then_lost_with_its_age_from_the_injected_now():
    m = DashboardModel(DashboardParams(stale_after_s=2.0, lost_after_s=10.0))
    m.ingest_message(_state(), now_s=100.0)
    assert [(v["status"], v["age_s"]) for v in m.view(101.5)["vessels"]] == [("live", 1.5)]
    assert [(v["status"], v["age_s"]) for v in m.view(103.0)["vessels"]] == [("stale", 3.0)]
    assert [(v["status"], v["age_s"]) for v in m.view(111.0)["vessels"]] == [("lost", 11.0)]
    m.ingest_message(_state(t=2.0), now_s=111.0)
    assert _vessel(m.view(111.0))["status"] == "live"


def test_vessel_heard_only_on_other_topics_is_waiting_not_live():
    m = DashboardModel()
    m.ingest_message(_plan(), 5.0)
    v = _vessel(m.view(5.0))
    assert v["status"] == "waiting" and v["age_s"] is None and v["pose"] is None


def test_staleness_thresholds_are_exclusive():
    assert staleness(None, 2.0, 10.0) == "waiting"
    assert staleness(2.0, 2.0, 10.0) == "live"
    assert staleness(2.01, 2.0, 10.0) == "stale"
    assert staleness(10.0, 2.0, 10.0) == "stale"
    assert staleness(10.01, 2.0, 10.0) == "lost"


def test_lost_vessel_is_kept_unless_a_drop_time_is_set():
    m = DashboardModel(DashboardParams(vessel_drop_after_s=0.0))
    m.ingest_message(_state(), 0.0)
    m.tick(1e6)
    assert _vessel(m.view(1e6))["status"] == "lost"
    m = DashboardModel(DashboardParams(vessel_drop_after_s=60.0))
    m.ingest_message(_state(), 0.0)
    m.tick(30.0)
    assert len(m.view(30.0)["vessels"]) == 1
    m.tick(61.0)
    assert m.view(61.0)["vessels"] == []


# --------------------------------------------------------------------------- history


def test_history_keeps_the_last_points_and_skips_moves_below_the_step():
    m = DashboardModel(DashboardParams(history_points=5, history_min_step_m=0.1))
    for k in range(20):
        m.ingest_message(_state(t=k, n=0.2 * k, e=0.0), float(k))
        m.ingest_message(_state(t=k + 0.5, n=0.2 * k + 0.05, e=0.0), k + 0.5)  # 5 cm: not appended
    v = _vessel(m.view(20.0))
    assert v["history_end"] == 20
    assert v["history"] == [[pytest.approx(0.2 * k), 0.0] for k in range(15, 20)]


def test_tick_carries_only_points_appended_since_the_previous_tick():
    m = DashboardModel(DashboardParams(history_min_step_m=0.0))
    for k in range(3):
        m.ingest_message(_state(t=k, n=float(k)), float(k))
    assert _vessel(m.tick(3.0))["history"] == [[0.0, 2.0], [1.0, 2.0], [2.0, 2.0]]
    assert _vessel(m.tick(3.1))["history"] == []
    m.ingest_message(_state(t=4, n=4.0), 4.0)
    t3 = _vessel(m.tick(4.0))
    assert (t3["history"], t3["history_end"]) == ([[4.0, 2.0]], 4)
    full = _vessel(m.view(4.0))
    assert full["history"] == [[0.0, 2.0], [1.0, 2.0], [2.0, 2.0], [4.0, 2.0]]


def test_view_does_not_advance_the_tick_cursor():
    m = DashboardModel()
    m.ingest_message(_state(), 1.0)
    m.view(1.0)
    m.view(1.0)
    assert _vessel(m.tick(1.0))["history"] == [[1.0, 2.0]]


def test_vessel_clock_going_back_starts_a_new_history_epoch():
    m = DashboardModel(DashboardParams(history_min_step_m=0.0))
    m.ingest_message(_state(t=50.0, n=5.0), 1.0)
    m.ingest_message(_plan(t=50.0), 1.0)
    m.ingest_message(_state(t=51.0, n=6.0), 2.0)
    m.ingest_message(_state(t=0.5, n=0.0), 3.0)  # a new run: simulated time restarted
    v = _vessel(m.view(3.0))
    assert (v["history_epoch"], v["history_end"], v["history"]) == (1, 1, [[0.0, 2.0]])
    assert v["plan"] is None


# --------------------------------------------------------------------------- plan


def _bernstein_point(cps: list[list[float]], s: float) -> tuple[float, float]:
    n = len(cps) - 1
    b = [comb(n, i) * s**i * (1.0 - s) ** (n - i) for i in range(n + 1)]  # eq. (5.29)
    return sum(bi * p[0] for bi, p in zip(b, cps, strict=True)), sum(
        bi * p[1] for bi, p in zip(b, cps, strict=True)
    )


def test_plan_gives_waypoints_target_and_the_sampled_current_segment():
    m = DashboardModel(DashboardParams(segment_samples=5))
    msg = _plan()
    m.ingest_message(msg, 2.0)
    m.ingest_message(_state(n=1.0, e=2.0), 2.0)
    plan = _vessel(m.view(3.0))["plan"]
    assert plan["planner"] == "sf" and plan["age_s"] == 1.0
    assert plan["waypoints"] == [[0.0, 0.0], [4.0, 0.0], [8.0, 3.0]]
    assert plan["target"] == [12.0, 3.0] and plan["segment_index"] == 1
    cps = [[p.north_m, p.east_m] for p in msg.control_points]
    assert len(cps) == 8 and len(plan["segment"]) == 5
    for j, (n, e) in enumerate(plan["segment"]):
        en, ee = _bernstein_point(cps, j / 4)  # eq. (5.28)
        assert (n, e) == (pytest.approx(en, abs=1e-3), pytest.approx(ee, abs=1e-3))
    assert plan["next_waypoint"] == [pytest.approx(cps[-1][0], abs=1e-3), pytest.approx(cps[-1][1], abs=1e-3)]
    assert _vessel(m.view(3.0))["panel"]["distance_to_target_m"] == pytest.approx(
        math.hypot(11.0, 1.0), abs=0.01
    )


def test_bezier_polyline_needs_two_finite_points():
    assert bezier_polyline([[1.0, 2.0]], 10) == []
    assert bezier_polyline([[0.0, 0.0], [math.inf, 0.0]], 10) == []
    assert bezier_polyline([[0.0, 0.0], [2.0, 4.0]], 3) == [[0.0, 0.0], [1.0, 2.0], [2.0, 4.0]]


_coord = st.floats(-1e3, 1e3, allow_nan=False)


@given(st.lists(st.tuples(_coord, _coord), min_size=2, max_size=8), st.integers(2, 40))
def test_bezier_polyline_starts_and_ends_at_the_end_control_points_inside_their_box(points, samples):
    cps = [list(p) for p in points]
    line = bezier_polyline(cps, samples)
    assert len(line) == samples
    assert line[0] == [pytest.approx(cps[0][0], abs=2e-3), pytest.approx(cps[0][1], abs=2e-3)]
    assert line[-1] == [pytest.approx(cps[-1][0], abs=2e-3), pytest.approx(cps[-1][1], abs=2e-3)]
    lo_n, hi_n = min(p[0] for p in cps), max(p[0] for p in cps)
    lo_e, hi_e = min(p[1] for p in cps), max(p[1] for p in cps)
    for n, e in line:  # convex hull property of Bézier curves, checked on its bounding box
        assert lo_n - 2e-3 <= n <= hi_n + 2e-3 and lo_e - 2e-3 <= e <= hi_e + 2e-3


# --------------------------------------------------------------------------- encounters


def test_encounters_carry_situation_role_cpa_tcpa_and_a_risk_colour():
    m = DashboardModel(DashboardParams(danger_tcpa_s=20.0))
    m.ingest_track(_track("ts1"), 1.0)
    encs = [
        _encounter("sil/ts1", risk=True, tcpa=15.0),
        _encounter("sil/ts2", risk=True, tcpa=45.0),
        _encounter("sil/ts3", risk=False, situation=Situation.CROSSING),
        _encounter("sil/ts4", risk=False, situation=Situation.NONE),
    ]
    m.ingest_message(tm.encounters_message("cse1", 1.0, encs), 1.0)
    out = {e["obstacle_id"]: e for e in _vessel(m.view(1.0))["encounters"]}
    e1 = out["sil/ts1"]
    assert (e1["situation"], e1["situation_label"], e1["role"], e1["role_label"]) == (
        "head_on",
        "head-on",
        "give_way",
        "give way",
    )
    assert (e1["rule"], e1["cpa_m"], e1["tcpa_s"], e1["risk"], e1["tracked"]) == (
        "Rule 14",
        1.25,
        15.0,
        True,
        True,
    )
    assert {k: e["level"] for k, e in out.items()} == {
        "sil/ts1": "danger",
        "sil/ts2": "risk",
        "sil/ts3": "watch",
        "sil/ts4": "clear",
    }
    assert all(e["color"] == RISK_COLORS[e["level"]] for e in out.values())
    assert not out["sil/ts2"]["tracked"]
    assert e1["label"] == "head-on · give way · Rule 14 | CPA 1.25 m  TCPA 15 s"


def test_risk_level_rules():
    assert risk_level("head_on", True, 10.0, 5.0, danger_tcpa_s=20.0) == "danger"
    assert risk_level("head_on", True, 10.0, -1.0, danger_tcpa_s=20.0) == "risk"  # past CPA, still near
    assert risk_level("crossing", True, 1.0, 100.0, radius_m=1.5) == "danger"  # inside the safety circle
    assert risk_level("crossing", True, 10.0, 100.0, radius_m=1.5) == "risk"
    assert risk_level("overtaking", False, 10.0, 5.0) == "watch"
    assert risk_level("none", False, 1.0, 5.0) == "clear"
    assert risk_level("unknown(9)", False, 1.0, 5.0) == "clear"


def test_encounter_label_without_role_and_past_tcpa():
    label = encounter_label(
        {
            "situation_label": "crossing",
            "role": "none",
            "role_label": "none",
            "rule": "",
            "cpa_m": 3.0,
            "tcpa_s": -2.0,
        }
    )
    assert label == "crossing | CPA 3.00 m  TCPA past"


# --------------------------------------------------------------------------- health


def test_health_gives_link_ages_now_rejections_and_planner_step_time():
    m = DashboardModel()
    health = tm.health_message(
        "cse1",
        5.0,
        links={"mavlink": tm.LinkStatus(True, 0.5, 100, 2), "tracks": tm.LinkStatus(False, None, 0, 0)},
        rejected_tracks_by_reason={"jump": 2, "too_old": 3},
        rejected_mavlink_frames_by_reason={"crc": 4},
        planner_step_ms=[2.0, 4.0, 6.0],
        qp_fallbacks=1,
        bus_up=True,
    )
    m.ingest_message(health, 10.0)
    p = _vessel(m.view(12.0))["panel"]
    assert p["links"] == [
        {"name": "mavlink", "up": True, "age_s": 2.5, "received": 100, "rejected": 2},  # 0.5 s + 2 s since
        {"name": "tracks", "up": False, "age_s": None, "received": 0, "rejected": 0},
    ]
    assert p["rejected_tracks"] == {"total": 5, "by_reason": {"jump": 2, "too_old": 3}}
    assert p["rejected_frames"] == {"total": 4, "by_reason": {"crc": 4}}
    assert p["planner_step_ms"] == {"count": 3, "last": 6.0, "mean": 4.0, "p95": 6.0, "max": 6.0}
    assert (p["qp_fallbacks"], p["bus_up"], p["health_age_s"]) == (1, True, 2.0)
    # an older daemon sends no stuck-planner counters: unknown, not 0
    assert (p["stuck_fallbacks"], p["planner_steps"], p["stuck_fallback_fraction"]) == (None, None, None)


def test_health_shows_the_stuck_planner_fallbacks_and_their_share_of_the_planner_steps():
    m = DashboardModel()
    m.ingest_message(tm.health_message("cse1", 5.0, stuck_fallbacks=3, planner_steps=40), 10.0)
    p = _vessel(m.view(10.0))["panel"]
    assert (p["stuck_fallbacks"], p["planner_steps"], p["stuck_fallback_fraction"]) == (3, 40, 0.075)
    m.ingest_message(tm.health_message("cse1", 6.0, stuck_fallbacks=0, planner_steps=0), 11.0)
    p = _vessel(m.view(11.0))["panel"]
    assert (p["stuck_fallbacks"], p["planner_steps"], p["stuck_fallback_fraction"]) == (0, 0, None)


def test_a_vessel_without_health_has_no_stuck_planner_counters():
    m = DashboardModel()
    m.ingest_message(tm.state_message("cse1", 1.0, VesselState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)), 1.0)
    p = _vessel(m.view(1.0))["panel"]
    assert (p["stuck_fallbacks"], p["planner_steps"], p["stuck_fallback_fraction"]) == (None, None, None)


# --------------------------------------------------------------------------- tracks


def test_track_view_has_velocity_from_course_and_speed_and_a_default_radius():
    m = DashboardModel(DashboardParams(default_radius_m=2.5))
    m.ingest_track(_track("ts1", n=3.0, e=4.0, vn=0.0, ve=2.0, r=0.0), 1.0)
    (t,) = m.view(1.0)["tracks"]
    assert (t["key"], t["source"], t["id"]) == ("sil/ts1", "sil", "ts1")
    assert (t["north_m"], t["east_m"], t["cog_deg"], t["sog_mps"]) == (3.0, 4.0, 90.0, 2.0)
    assert t["velocity_north_mps"] == pytest.approx(0.0, abs=1e-4) and t["velocity_east_mps"] == 2.0
    assert (t["radius_m"], t["radius_default"]) == (2.5, True)
    assert (t["status"], t["vessel"]) == ("live", None)


def test_track_goes_stale_then_is_dropped():
    m = DashboardModel(DashboardParams(track_stale_after_s=5.0, track_drop_after_s=60.0))
    m.ingest_track(_track(), 0.0)
    assert m.tick(4.0)["tracks"][0]["status"] == "live"
    assert [(t["status"], t["age_s"]) for t in m.tick(6.0)["tracks"]] == [("stale", 6.0)]
    assert m.tick(61.0)["tracks"] == []


def test_the_own_track_of_a_known_vessel_is_flagged_as_that_vessel():
    m = DashboardModel()
    m.ingest_message(_state("cse1"), 1.0)
    m.ingest_track(
        track_from_obstacle(Obstacle("cse1", 1.0, 2.0, 0.0, 0.0, 1.5), timestamp_s=1.0, source="seaguide"),
        1.0,
    )
    m.ingest_track(_track("ts1"), 1.0)
    assert {t["key"]: t["vessel"] for t in m.view(1.0)["tracks"]} == {
        "seaguide/cse1": "cse1",
        "sil/ts1": None,
    }


def test_new_tracks_beyond_the_limit_are_rejected_updates_are_not():
    m = DashboardModel(DashboardParams(max_tracks=2))
    assert m.ingest_track(_track("a"), 1.0) and m.ingest_track(_track("b"), 1.0)
    assert not m.ingest_track(_track("c"), 1.0)
    assert m.ingest_track(_track("a", n=1.0), 2.0)
    assert m.rejected == {"too_many_tracks": 1}
    assert [t["key"] for t in m.view(2.0)["tracks"]] == ["sil/a", "sil/b"]


# --------------------------------------------------------------------------- the whole view


def test_several_vessels_appear_without_configuration_with_stable_colours():
    m = DashboardModel()
    for vid in ("zulu", "alpha", "mike"):
        m.ingest_message(_state(vid), 1.0)
    m.ingest_message(_state("alpha", t=2.0), 2.0)
    view = m.view(2.0)
    assert [(v["id"], v["color"]) for v in view["vessels"]] == [("alpha", 1), ("mike", 2), ("zulu", 0)]


def test_view_and_tick_are_plain_json():
    m = DashboardModel()
    m.ingest_message(_state(), 1.0)
    m.ingest_message(_plan(), 1.0)
    m.ingest_message(tm.encounters_message("cse1", 1.0, [_encounter("sil/ts1")]), 1.0)
    m.ingest_message(tm.health_message("cse1", 1.0, links={"mavlink": tm.LinkStatus(True, 0.1)}), 1.0)
    m.ingest_track(_track(), 1.0)
    for view in (m.view(2.0), m.tick(2.0)):
        again = json.loads(json.dumps(view, allow_nan=False))
        assert again == view
    assert m.tick(2.1)["seq"] == 2


def test_enum_labels_and_unknown_numbers():
    assert enum_label(pb.Situation, pb.SITUATION_HEAD_ON, "SITUATION_") == "head_on"
    assert enum_label(pb.GuidanceMode, 99, "GUIDANCE_MODE_") == "unknown(99)"


def test_parse_vessel_key():
    assert parse_vessel_key("seaguide/vessels/cse1/plan") == ("cse1", "plan")
    assert parse_vessel_key("fleet/a/b/v7/state", "fleet/a/b") == ("v7", "state")
    for bad in (
        "seaguide/vessels/cse1",
        "seaguide/vessels//state",
        "seaguide/vessels/cse1/nope",
        "x/cse1/state",
    ):
        with pytest.raises(ValueError):
            parse_vessel_key(bad)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"stale_after_s": 5.0, "lost_after_s": 5.0}, "lost_after_s"),
        ({"track_stale_after_s": 10.0, "track_drop_after_s": 5.0}, "track_drop_after_s"),
        ({"vessel_drop_after_s": 3.0}, "vessel_drop_after_s"),
        ({"vessels_prefix": "a//b"}, "vessels_prefix"),
    ],
)
def test_inconsistent_params_name_the_key(kwargs, key):
    with pytest.raises(ParamError, match=key):
        DashboardModel(DashboardParams(**kwargs))


# --------------------------------------------------------------------------- following the vessel


def test_follow_box_is_centred_on_the_pose_and_holds_the_segment_and_encounter_tracks():
    pose = {"north_m": 100.0, "east_m": -50.0}
    box = follow_box(pose, [[130.0, -50.0], [100.0, -70.0]], [(100.0, 200.0, 40.0)], 10.0, 3000.0)
    assert box == {"center": [100.0, -50.0], "half_m": 290.0}  # the track's far edge: 250 + 40 east
    assert follow_box(pose, [[101.0, -50.0]], [], 10.0, 3000.0)["half_m"] == 10.0  # the minimum
    assert follow_box(pose, [[9100.0, -50.0]], [], 10.0, 3000.0)["half_m"] == 3000.0  # the maximum
    assert follow_box(None, [[1.0, 2.0]], [], 10.0, 3000.0) is None


def test_vessel_view_carries_its_follow_box_and_the_span_that_switches_it_on():
    m = DashboardModel(DashboardParams(follow_span_m=150.0, follow_min_half_m=1.0))
    m.ingest_message(_plan(), 1.0)
    m.ingest_message(_state(n=1.0, e=2.0), 1.0)
    view = m.view(1.5)
    box = _vessel(view)["follow"]
    assert box["center"] == [1.0, 2.0]
    segment = _vessel(view)["plan"]["segment"]
    assert box["half_m"] >= max(max(abs(n - 1.0), abs(e - 2.0)) for n, e in segment) - 1e-3
    assert view["params"]["follow_span_m"] == 150.0
    with pytest.raises(ParamError, match="follow_max_half_m"):
        DashboardParams(follow_min_half_m=20.0, follow_max_half_m=10.0).validate()
