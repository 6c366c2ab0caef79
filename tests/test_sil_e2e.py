"""SIL end to end: ``sil-vessel`` and ``guidance-service`` as separate processes on loopback.

Every test starts what it needs on loopback ports (:mod:`sil_vessel.harness.run`): the daemon (a
Zenoh peer listening on loopback, or a client of a hub when the test is about the router), the
vessel with a thesis scenario whose traffic it publishes on Zenoh, a ground-station recorder on
the vessel's second MAVLink port. Outcomes are judged from the recorded trajectory (simulated
time from ``time_boot_ms``), as the in-process runner judges them.

Speed: the scenario runs are in lockstep at ``--speedup max`` (``docs/lockstep.md``): the vessel
advances past each pose sample only once the daemon has answered it, so a run is a function of
its inputs alone, bit for bit, whatever the host's load, and is judged once (no retry). The
failsafe tests run free at a low speedup (``SEAGUIDE_SIL_SPEEDUP``, default 20x, for the others):
a host stall is then simulated time, so they use the default 1 s timeouts at a low speedup.
The scenario runs report every obstacle at t = 0 (``[traffic] stagger = false``) and settle
0.3 s (``mission.settle_s``) before planning, so the first leg sees them all, as in-process.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned
from guidance_service.sim.scenario import load_scenario
from sil_vessel.harness.procs import Proc, executable
from sil_vessel.harness.recorder import Recorder
from sil_vessel.harness.run import SilRun, run_sil_scenario

pytestmark = [pytest.mark.sil]

REPO = Path(__file__).resolve().parents[1]
THESIS = sorted((REPO / "scenarios" / "thesis").glob("*.toml"))
SPEEDUP = float(os.environ.get("SEAGUIDE_SIL_SPEEDUP", "20"))
RELAXED_SIL = "[autopilot]\nsetpoint_timeout_s = 3.0\n[traffic]\nstagger = false\n"
RELAXED_DAEMON = {"timeouts.telemetry_s": 3.0, "mission.settle_s": 0.3}
THRUST_SCENARIOS = ("02_head_on", "03_crossing", "07_complex")
LOCKSTEP_SIL = "[traffic]\nstagger = false\n"
LOCKSTEP_DAEMON = {"mission.settle_s": 0.3}


def _by_name(name: str) -> Path:
    return next(p for p in THESIS if p.stem == name)


def _logs(res: SilRun) -> str:
    out = []
    for suffix in ("daemon.log", "sil.log"):
        p = res.out_dir / f"{res.scenario.name}__{res.method}__{res.mode}.{suffix}"
        if p.exists():
            lines = p.read_text(errors="replace").splitlines()
            out.append(f"--- {p.name} (last lines)\n" + "\n".join(lines[-25:]))
    return "\n".join(out)


def assert_reached_safely(res: SilRun) -> None:
    """Reached, no collision, and the evaluator judged every obstacle of the recorded trajectory.

    The COLREGs verdict itself is asserted on the in-process runs (tests/test_scenario_suite.py,
    deterministic): over SIL, two processes at 20x on a loaded machine shift the trajectory
    enough to flip checks near their scaled thresholds (seen: C1b's 7.5 s, C2's 30 deg), so a
    per-run COLREGs expectation here would test the machine's load, not the planner."""
    assert res.run is not None, f"no run: {res.error}\n{_logs(res)}"
    r = res.run
    problems = []
    if not r.reached:
        problems.append(
            f"not reached (daemon arrived={res.summary.get('arrived')}, {res.error or 'no error'})"
        )
    if r.collision:
        problems.append(f"collision (min clearance {r.min_clearance_m:.2f} m)")
    ids = [t.id for t in r.evaluation.targets]
    if ids != [o.id for o in res.scenario.obstacles]:
        problems.append(f"evaluated targets {ids} are not the scenario's obstacles")
    if problems:
        pytest.fail(
            f"{res.scenario.name}/{res.method}/{res.mode}: " + "; ".join(problems) + "\n" + _logs(res)
        )


# --------------------------------------------------------------------------- the scenarios

MATRIX = [(p.stem, m, "position") for p in THESIS for m in ("nf", "sf")] + [
    (name, m, "thrust") for name in THRUST_SCENARIOS for m in ("nf", "sf")
]


@pytest.mark.timeout(180)
@pytest.mark.parametrize(("name", "method", "mode"), MATRIX, ids=["-".join(x) for x in MATRIX])
def test_thesis_scenario_reaches_the_target_without_collision(tmp_path, name, method, mode):
    ctx: dict = {}
    res = run_sil_scenario(
        _by_name(name),
        method,
        mode,
        speedup=math.inf,
        out_dir=tmp_path,
        daemon_overrides=LOCKSTEP_DAEMON,
        sil_config=LOCKSTEP_SIL,
        lockstep=True,
        during=ctx.update,
    )
    assert res.daemon_status == 0, f"daemon exit {res.daemon_status}: {res.error}\n{_logs(res)}"
    assert_reached_safely(res)
    # the daemon saw the traffic over Zenoh and planned with it
    scenario = load_scenario(_by_name(name))
    if scenario.obstacles:
        assert res.summary["tracks"]["accepted"] > 0
        # and its AIS_VESSEL targets reached the ground station on the vessel's other link
        # (the daemon -> sil-vessel -> monitor link, as a GCS sees ArduPilot's AIS targets)
        ais = ctx["recorder"].ais_vessels
        assert 1 <= len(ais) <= len(scenario.obstacles), ais
        assert all(900_000_000 <= mmsi <= 999_999_999 for mmsi in ais), ais  # synthetic MMSIs
        origin = GeodeticOrigin()
        for _, lat, lon in ais.values():
            n, e = geodetic_to_ned(origin, lat, lon)
            assert math.hypot(n, e) < 100.0, (lat, lon)  # the basin, not (0, 0) or junk
    assert res.summary["planner_calls"] >= len(res.summary["waypoints"]) - 1


# --------------------------------------------------------------------------- failsafes


def _wait(pred, timeout_s: float, step_s: float = 0.02) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        if pred():
            return True
        time.sleep(step_s)
    return pred()


@pytest.mark.timeout(120)
def test_daemon_killed_with_sigkill_the_vessel_holds_within_1_2_s(tmp_path):
    speedup = 2.0
    seen: dict[str, float] = {}

    def kill_daemon(ctx):
        rec: Recorder = ctx["recorder"]
        assert _wait(lambda: any(m == 15 and armed for _, m, armed, _ in rec.heartbeats), 30), "never GUIDED"
        assert _wait(lambda: rec.last_time_s > 12.0, 30)
        t_sim = rec.last_time_s + (time.monotonic() - rec.last_wall) * speedup
        ctx["daemon"].signal(9)
        seen["kill_t"] = t_sim
        assert _wait(lambda: any(m == 4 and t >= t_sim for t, m, _, _ in rec.heartbeats), 10), "no HOLD"
        seen["hold_t"] = next(t for t, m, _, _ in rec.heartbeats if m == 4 and t >= t_sim)
        time.sleep(4.0 / speedup)

    res = run_sil_scenario(
        _by_name("02_head_on"),
        "sf",
        "position",
        speedup=speedup,
        out_dir=tmp_path,
        during=kill_daemon,
        time_limit_s=30.0,
    )
    assert "kill_t" in seen and "hold_t" in seen, res.error
    delay = seen["hold_t"] - seen["kill_t"]
    assert delay <= 1.2, f"HOLD {delay:.2f} s after the daemon died"
    after = [s for s in res.samples if s.t_s > seen["hold_t"] + 1.5]
    assert after and max(math.hypot(s.state.surge_mps, s.state.sway_mps) for s in after) < 0.15


def _sil_restart(ctx) -> Proc:
    return Proc("sil-vessel", ctx["sil_args"], ctx["out"] / f"{ctx['tag']}.sil2.log")


@pytest.mark.timeout(150)
def test_sil_killed_the_daemon_reports_the_link_lost_and_recovers_when_it_returns(tmp_path):
    speedup = 10.0
    notes: dict[str, object] = {}

    def kill_and_restart(ctx):
        daemon: Proc = ctx["daemon"]
        assert daemon.wait_for(r"event=engaged", 30), daemon.text()[-2000:]
        time.sleep(15.0 / speedup)
        ctx["sil"].signal(9)
        ctx["sil"].popen.wait(5)
        notes["lost"] = daemon.wait_for(r"event=link_lost", 10) is not None
        notes["stale"] = daemon.wait_for(r"event=telemetry_stale", 10) is not None  # logged just after
        time.sleep(0.5)
        assert daemon.popen.poll() is None, "the daemon died with the vessel"
        sil = _sil_restart(ctx)
        ctx["sil"] = sil
        assert sil.wait_for("ready:", 30), sil.text()
        notes["restored"] = daemon.wait_for(r"event=link_restored|event=vessel_reboot", 15) is not None
        notes["engaged_again"] = _wait(lambda: daemon.text().count("event=engaged") >= 2, 20)

    res = run_sil_scenario(
        _by_name("02_head_on"),
        "sf",
        "position",
        speedup=speedup,
        out_dir=tmp_path,
        during=kill_and_restart,
        daemon_overrides=RELAXED_DAEMON,
        sil_config=RELAXED_SIL,
        time_limit_s=90.0,
    )
    assert notes == {"lost": True, "stale": True, "restored": True, "engaged_again": True}, _logs(res)
    assert res.daemon_status == 0 and res.summary["arrived"], _logs(res)
    assert res.summary["mavlink"]["epochs"] >= 2


def _write_key(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.timeout(120)
def test_signing_with_a_wrong_key_means_no_motion_and_the_right_key_works(tmp_path):
    vessel_key = _write_key(tmp_path / "vessel.key", "correct horse battery staple")
    wrong = _write_key(tmp_path / "wrong.key", "a" * 64)

    def wait_a_while(ctx):
        time.sleep(2.0)

    res = run_sil_scenario(
        _by_name("02_head_on"),
        "sf",
        "position",
        speedup=10.0,
        out_dir=tmp_path / "wrong",
        during=wait_a_while,
        daemon_overrides={"mavlink.signing_key_file": str(wrong)},
        time_limit_s=3.0,
        sil_extra_args=["--signing-key-file", str(vessel_key)],
    )
    assert res.samples, "the recorder saw nothing"
    start = res.samples[0].state
    assert all(
        math.hypot(s.state.north_m - start.north_m, s.state.east_m - start.east_m) < 0.01 for s in res.samples
    )
    assert res.samples[-1].t_s > 15.0
    assert res.heartbeats and not any(armed for _, _, armed, _ in res.heartbeats)
    sil_log = (tmp_path / "wrong" / "02_head_on__sf__position.sil.log").read_text()
    rej = int(sil_log.split("'REJ_SIGN': ")[1].split(",")[0])
    assert rej > 0, sil_log
    assert not res.summary.get("arrived") and res.summary["mavlink"]["epochs"] == 0

    ok = run_sil_scenario(
        _by_name("02_head_on"),
        "sf",
        "position",
        speedup=SPEEDUP,
        out_dir=tmp_path / "right",
        daemon_overrides={"mavlink.signing_key_file": str(vessel_key), **RELAXED_DAEMON},
        sil_config=RELAXED_SIL,
        sil_extra_args=["--signing-key-file", str(vessel_key)],
    )
    assert ok.summary.get("arrived"), _logs(ok)
    assert ok.summary["mavlink"]["rejected"]["signature"] == 0


# --------------------------------------------------------------------------- the bus


@pytest.mark.timeout(120)
def test_a_flood_of_malformed_tracks_neither_slows_nor_kills_the_daemon(tmp_path):
    import zenoh

    from guidance_service.bus.session import open_session
    from guidance_service.wire.track_pb2 import Track

    sent = {"n": 0}

    def flood(ctx):
        session = open_session("client", connect=[f"tcp/127.0.0.1:{ctx['ports']['zenoh']}"])
        try:
            bad = [
                (b"\xff\x00garbage", zenoh.Encoding.APPLICATION_PROTOBUF),
                (b'{"id": "x1", "north_m": NaN}', zenoh.Encoding.APPLICATION_JSON),
                (
                    b'{"id": "x2", "latitude_deg": 91.0, "longitude_deg": 181.0}',
                    zenoh.Encoding.APPLICATION_JSON,
                ),
                (b'{"id": "x3", "speed_over_ground_mps": 52.6278}', zenoh.Encoding.APPLICATION_JSON),
                (b"\x00" * 70000, zenoh.Encoding.APPLICATION_PROTOBUF),
                (Track(id="x5", north_m=math.nan).SerializeToString(), zenoh.Encoding.APPLICATION_PROTOBUF),
            ]
            block = zenoh.CongestionControl.BLOCK  # deliver every payload: the flood is the test
            pubs = [
                session.declare_publisher(f"seaguide/tracks/evil/x{i}", congestion_control=block)
                for i in range(len(bad))
            ]
            for k in range(10_000):
                payload, enc = bad[k % len(bad)]
                pubs[k % len(bad)].put(payload, encoding=enc)
                sent["n"] += 1
            time.sleep(0.5)
        finally:
            session.close()

    res = run_sil_scenario(
        _by_name("02_head_on"),
        "sf",
        "position",
        speedup=SPEEDUP,
        out_dir=tmp_path,
        during=flood,
        daemon_overrides=RELAXED_DAEMON,
        sil_config=RELAXED_SIL,
    )
    assert sent["n"] == 10_000
    assert res.daemon_status == 0, _logs(res)
    assert_reached_safely(res)
    rejected = res.summary["tracks"]["rejected"]
    assert sum(rejected.values()) >= 10_000, rejected
    assert {
        "protobuf",
        "json",
        "non_finite",
        "not_available_position",
        "not_available_speed",
        "too_large",
    } <= set(rejected)


@pytest.fixture
def hub_endpoint(tmp_path) -> Iterator[tuple[str, list[Proc], object]]:
    procs: list[Proc] = []
    bound = {"endpoint": "tcp/127.0.0.1:0"}  # the first hub binds any port; a restart binds the same

    def start() -> Proc:
        p = Proc(
            "hub",
            [sys.executable, "-m", "sil_vessel.harness.hub", "--listen", bound["endpoint"]],
            tmp_path / f"hub{len(procs)}.log",
        )
        procs.append(p)
        m = p.wait_for(r"READY (tcp/127\.0\.0\.1:[1-9]\d*)", 20)
        assert m, p.text()
        bound["endpoint"] = m.group(1)
        return p

    start()
    try:
        yield bound["endpoint"], procs, start
    finally:
        for p in procs:
            p.stop()


@pytest.mark.timeout(150)
def test_after_a_zenoh_router_restart_tracks_and_telemetry_resume(tmp_path, hub_endpoint):
    from guidance_service.bus.session import open_session
    from guidance_service.wire import telemetry_pb2 as pb
    from guidance_service.wire.codec import decode_message

    endpoint, procs, start_hub = hub_endpoint
    got: dict[str, list[tuple[float, object]]] = {"state": [], "health": []}

    def on_state(sample):
        got["state"].append((time.monotonic(), decode_message(pb.VesselState, sample.payload.to_bytes())))

    def on_health(sample):
        got["health"].append((time.monotonic(), decode_message(pb.Health, sample.payload.to_bytes())))

    viewer = open_session("client", connect=[endpoint])
    viewer.declare_subscriber("seaguide/vessels/cse1/state", on_state)
    viewer.declare_subscriber("seaguide/vessels/cse1/health", on_health)
    marks: dict[str, float] = {}

    def restart_router(ctx):
        assert _wait(lambda: len(got["state"]) > 3, 30), "no telemetry through the router"
        assert _wait(
            lambda: any(
                h.links["tracks"].messages_received > 0 for _, h in got["health"] if "tracks" in h.links
            ),
            30,
        ), "no tracks through the router"
        procs[-1].stop()
        marks["down"] = time.monotonic()
        time.sleep(1.0)
        start_hub()
        marks["up"] = time.monotonic()
        assert _wait(lambda: any(t > marks["up"] for t, _ in got["state"]), 20), "telemetry did not resume"

        def tracks_after() -> bool:
            after = [h for t, h in got["health"] if t > marks["up"] and "tracks" in h.links]
            return (
                len(after) >= 2
                and after[-1].links["tracks"].messages_received > after[0].links["tracks"].messages_received
            )

        assert _wait(tracks_after, 20), "tracks did not resume"
        marks["resumed"] = time.monotonic()

    try:
        res = run_sil_scenario(
            _by_name("02_head_on"),
            "sf",
            "position",
            speedup=5.0,
            out_dir=tmp_path,
            during=restart_router,
            router=endpoint,
            daemon_overrides=RELAXED_DAEMON,
            sil_config=RELAXED_SIL,
            time_limit_s=100.0,
        )
    finally:
        viewer.close()
    assert "resumed" in marks, _logs(res)
    assert res.daemon_status == 0 and res.summary["arrived"], _logs(res)
    healths = [h for _, h in got["health"]]
    assert any(h.bus_up for h in healths)


# --------------------------------------------------------------------------- missions


@pytest.mark.timeout(150)
def test_a_ground_station_mission_upload_changes_the_target(tmp_path):
    first, second = (-8.0, 0.0), (-6.0, 6.0)
    marks: dict[str, object] = {}

    def gcs(ctx):
        rec: Recorder = ctx["recorder"]
        daemon: Proc = ctx["daemon"]
        assert _wait(lambda: rec.messages > 10, 20)
        time.sleep(0.5)
        assert "event=engaged" not in daemon.text(), "moved without a mission"
        assert rec.upload_mission([first]), "first upload refused"
        assert daemon.wait_for(r"event=engaged", 30), daemon.text()[-3000:]
        assert _wait(lambda: rec.last_time_s > 30.0, 30)
        assert rec.upload_mission([second], origin=(63.44, 10.40, 0.0)), "second upload refused"  # global
        assert _wait(lambda: daemon.text().count("event=mission_downloaded") >= 3, 20), daemon.text()[-3000:]
        marks["uploaded_t"] = rec.last_time_s

    scenario = _by_name("02_head_on")
    res = run_sil_scenario(
        scenario,
        "sf",
        "position",
        speedup=10.0,
        out_dir=tmp_path,
        during=gcs,
        daemon_overrides={"mission.source": "vessel", **RELAXED_DAEMON},
        sil_config=RELAXED_SIL,
        time_limit_s=90.0,
    )
    assert "uploaded_t" in marks, _logs(res)
    assert res.daemon_status == 0 and res.summary["arrived"], _logs(res)
    ((seq, n, e),) = res.summary["targets"]
    assert seq == 1 and math.hypot(n - second[0], e - second[1]) < 0.02  # lat/lon 1e-7 deg ~ 1 cm
    last = res.samples[-1].state
    assert math.hypot(last.north_m - second[0], last.east_m - second[1]) < 0.4
    log = (tmp_path / "02_head_on__sf__position.daemon.log").read_text()
    assert "event=mission_downloaded" in log and "event=target_reached" in log


@pytest.mark.timeout(150)
def test_a_restarted_daemon_resumes_the_mission_where_it_was(tmp_path):
    state = tmp_path / "progress.json"
    waypoints = [[4.0, 0.0], [-8.0, 0.0]]
    marks: dict[str, object] = {}

    def restart_daemon(ctx):
        daemon: Proc = ctx["daemon"]
        assert daemon.wait_for(r"event=target_reached .*seq=1", 60), daemon.text()[-3000:]
        daemon.stop()
        marks["first_exit"] = daemon.popen.returncode
        new = Proc(
            "guidance-service",
            [*executable("guidance-service"), "--config", str(ctx["cfg_file"])],
            ctx["out"] / f"{ctx['tag']}.daemon2.log",
        )
        ctx["daemon"] = new
        marks["resumed"] = new.wait_for(r"event=mission_resume index=1", 30) is not None

    res = run_sil_scenario(
        _by_name("02_head_on"),
        "sf",
        "position",
        speedup=10.0,
        out_dir=tmp_path,
        during=restart_daemon,
        daemon_overrides={
            "mission.waypoints_m": waypoints,
            "mission.state_file": str(state),
            **RELAXED_DAEMON,
        },
        sil_config=RELAXED_SIL,
        time_limit_s=90.0,
    )
    assert marks == {"first_exit": 0, "resumed": True}, _logs(res)
    assert res.daemon_status == 0 and res.summary["arrived"], _logs(res)
    assert '"index": 2' in state.read_text()
    last = res.samples[-1].state
    assert math.hypot(last.north_m + 8.0, last.east_m) < 0.4


@pytest.mark.timeout(120)
def test_sigterm_holds_and_exits_0_with_status_own_track_and_a_readable_tlog(tmp_path):
    from pymavlink import mavutil

    from guidance_service.bus.session import open_session
    from guidance_service.wire import telemetry_pb2 as pb
    from guidance_service.wire.codec import decode_message, decode_track

    tlog = tmp_path / "daemon.tlog"
    found: dict[str, object] = {}

    def query_then_stop(ctx):
        daemon: Proc = ctx["daemon"]
        rec: Recorder = ctx["recorder"]
        assert daemon.wait_for(r"event=engaged", 30), daemon.text()[-2000:]
        viewer = open_session("client", connect=[f"tcp/127.0.0.1:{ctx['ports']['zenoh']}"])
        try:
            tracks = []
            viewer.declare_subscriber(
                "seaguide/tracks/seaguide/cse1", lambda s: tracks.append(s.payload.to_bytes())
            )
            replies = list(viewer.get("seaguide/vessels/cse1/status", timeout=5.0))
            status = decode_message(pb.Status, replies[0].ok.payload.to_bytes())
            found["config_vessel"] = '"vessel_id":"cse1"' in status.config_json
            found["mode"] = status.guidance_mode
            assert _wait(lambda: len(tracks) > 0, 10), "no own Track"
            found["own_track"] = decode_track(tracks[-1]).id
        finally:
            viewer.close()
        daemon.signal(15)
        t_sim = rec.last_time_s
        found["exit"] = daemon.popen.wait(10)
        found["held"] = _wait(lambda: any(m == 4 and t >= t_sim for t, m, _, _ in rec.heartbeats), 10)

    res = run_sil_scenario(
        _by_name("02_head_on"),
        "sf",
        "position",
        speedup=5.0,
        out_dir=tmp_path,
        during=query_then_stop,
        daemon_overrides={"mavlink.tlog_file": str(tlog), **RELAXED_DAEMON},
        sil_config=RELAXED_SIL,
        time_limit_s=60.0,
    )
    assert found == {
        "config_vessel": True,
        "mode": pb.GUIDANCE_MODE_FOLLOWING,
        "own_track": "cse1",
        "exit": 0,
        "held": True,
    }, _logs(res)
    log = (tmp_path / "02_head_on__sf__position.daemon.log").read_text()
    assert "event=stop reason=signal hold=true" in log
    # the recording reads back with pymavlink's own log reader
    conn = mavutil.mavlink_connection(str(tlog))
    kinds: dict[str, int] = {}
    while (m := conn.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds.get("HEARTBEAT", 0) > 2 and kinds.get("LOCAL_POSITION_NED", 0) > 20
    assert kinds.get("SET_POSITION_TARGET_LOCAL_NED", 0) > 20 and kinds.get("COMMAND_LONG", 0) >= 2
