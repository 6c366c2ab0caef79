"""Lockstep between ``sil-vessel`` and ``guidance-service`` (``docs/lockstep.md``).

The bookkeeping (:class:`sil_vessel.clock.Lockstep`, the telemetry order, the daemon clock in
lockstep) as pure units; then end to end over loopback: two lockstep runs of a thesis scenario
with traffic, the second with a CPU-burning child process beside it (bounded by a timeout,
stopped by the test), give byte-identical trajectory CSVs.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from guidance_service.daemon.lockstep import answer_message, is_answer
from guidance_service.mavlink.clock import VesselClock
from guidance_service.mavlink.dialect import mavlink
from sil_vessel.clock import Lockstep, answer_stamp, pose_last

# --------------------------------------------------------------------------- units


def _local(ms: int):
    return mavlink.MAVLink_local_position_ned_message(ms, 1.0, 2.0, 0.0, 0.1, 0.2, 0.0)


def _attitude(ms: int):
    return mavlink.MAVLink_attitude_message(ms, 0.0, 0.0, 0.5, 0.0, 0.0, 0.1)


def _heartbeat():
    return mavlink.MAVLink_heartbeat_message(10, 3, 0, 0, 4, 3)


def test_pose_messages_go_last_in_their_order_and_the_rest_keeps_its_order():
    hb, att, loc = _heartbeat(), _attitude(100), _local(100)
    sys_status = mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    out = [(0, loc), (0, hb), (1, att), (0, att), (1, sys_status), (1, loc)]
    got = [(d, m.get_type()) for d, m in pose_last(out)]
    assert got == [
        (0, "HEARTBEAT"),
        (1, "SYS_STATUS"),
        (1, "ATTITUDE"),
        (0, "ATTITUDE"),
        (0, "LOCAL_POSITION_NED"),
        (1, "LOCAL_POSITION_NED"),
    ]


def test_a_sample_is_pending_until_its_link_answers_with_its_stamp():
    ls = Lockstep(link=0, timeout_s=1.0)
    assert not ls.sent([(1, _local(100)), (0, _attitude(100))])  # another link, not the stream
    assert ls.pending is None
    assert ls.sent([(0, _attitude(200)), (0, _local(200))])
    assert ls.pending == 200
    assert not ls.offer(1, answer_message(200))  # another link
    assert not ls.offer(0, _heartbeat())  # no stamp
    assert not ls.offer(0, answer_message(100))  # late: counted
    assert ls.stale_answers == 1 and ls.pending == 200
    assert ls.offer(0, answer_message(200))
    assert ls.pending is None and ls.answered == 1


def test_a_setpoint_stamped_with_the_sample_answers_it():
    sp = mavlink.MAVLink_set_position_target_local_ned_message(
        300, 1, 1, 1, 0, 1.0, 2.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0
    )
    assert answer_stamp(sp) == 300
    assert is_answer(sp, 300) and not is_answer(sp, 400) and not is_answer(None, 300)
    ls = Lockstep()
    ls.sent([(0, _local(300))])
    assert ls.offer(0, sp)


def test_a_timeout_is_counted_and_gives_up_the_sample():
    ls = Lockstep(timeout_s=0.5)
    ls.sent([(0, _local(100))])
    ls.waited(0.5, timed_out=True)
    assert ls.timeouts == 1 and ls.pending is None and ls.max_wait_s == 0.5
    with pytest.raises(ValueError, match="timeout_s"):
        Lockstep(timeout_s=0.0)


def test_the_lockstep_daemon_clock_is_the_latest_vessel_time_never_extrapolated():
    c = VesselClock(lockstep=True)
    assert c.wall(123.0) == -math.inf  # before any sample: only the discovery heartbeats run
    c.observe(0.1, c.wall(5.0))
    c.observe(0.2, c.wall(5.5))
    assert c.wall(99.0) == 0.2
    assert c.now(c.wall(1e6)) == 0.2
    assert c.rate == 1.0
    assert c.age(0.1, 0.2) == pytest.approx(0.1)
    free = VesselClock()
    assert free.wall(7.0) == 7.0


def test_the_answer_is_system_time_stamped_with_the_sample():
    m = answer_message(12_345)
    assert m.get_type() == "SYSTEM_TIME" and m.time_boot_ms == 12_345 and m.time_unix_usec == 0


def test_at_shutdown_a_new_sample_is_answered_with_its_stamp_and_nothing_else_is():
    from types import SimpleNamespace

    from guidance_service.daemon.lockstep import answer_sample

    sent = []
    link = SimpleNamespace(pose=SimpleNamespace(t_s=12.345), new_pose=True, send=sent.append)
    assert answer_sample(link) is True
    assert [(m.get_type(), m.time_boot_ms) for m in sent] == [("SYSTEM_TIME", 12_345)]
    link.new_pose = False  # no new sample since the last poll: no answer
    assert answer_sample(link) is False and len(sent) == 1
    link.new_pose, link.pose = True, None
    assert answer_sample(link) is False and len(sent) == 1


def test_a_batch_goes_in_few_datagrams_of_whole_frames_as_send_packs_them_and_a_bad_frame_left_out():
    import socket

    from guidance_service.mavlink.endpoint import BATCH_MAX_BYTES, MavlinkEndpoint

    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(5.0)
    ep = MavlinkEndpoint.open(0, f"udpout:127.0.0.1:{sink.getsockname()[1]}", 1, 1)
    try:
        good = [_local(10 * i) for i in range(40)]
        bad = mavlink.MAVLink_heartbeat_message(300, 3, 0, 0, 4, 3)  # type out of its uint8 range
        failed = ep.send_batch([*good[:20], bad, *good[20:]])
        assert [m for m, _ in failed] == [bad]
        frame = len(_local(0).pack(mavlink.MAVLink(None, 1, 1)))
        per = BATCH_MAX_BYTES // frame
        datagrams = [sink.recv(65535) for _ in range(math.ceil(40 / per))]
        assert all(len(d) <= BATCH_MAX_BYTES and len(d) % frame == 0 for d in datagrams)
        parser = mavlink.MAVLink(None)
        got = [m for d in datagrams for m in parser.parse_buffer(d) or []]
        assert [m.time_boot_ms for m in got] == [m.time_boot_ms for m in good]
        assert b"".join(datagrams) == b"".join(m.pack(ep.conn.mav) for m in good)  # the bytes of send()
        assert ep.counters.frames_out == 40
    finally:
        ep.close()
        sink.close()


# --------------------------------------------------------------------------- end to end

REPO = Path(__file__).resolve().parents[1]
SCENARIO = "03_crossing"
#: simulated seconds compared: the crossing encounter and its replans, not the whole run
DURATION_S = 60.0
#: long lockstep timeouts: a timeout (counted) is the only way a run could depend on the load
LONG_TIMEOUTS_SIL = ("--lockstep-timeout", "30", "--duration", f"{DURATION_S:g}")
LONG_TIMEOUTS_DAEMON = {"clock.lockstep_tracks_timeout_s": 30.0, "mission.settle_s": 0.3}


def _run(out_dir):
    from sil_vessel.harness.run import run_sil_scenario

    res = run_sil_scenario(
        REPO / "scenarios" / "thesis" / f"{SCENARIO}.toml",
        "sf",
        "position",
        speedup=math.inf,
        out_dir=out_dir,
        daemon_overrides=LONG_TIMEOUTS_DAEMON,
        sil_extra_args=LONG_TIMEOUTS_SIL,
        lockstep=True,
    )
    assert res.run is not None and not res.run.collision, res.error
    lock = res.summary["lockstep"]
    assert lock["tracks_timeouts"] == 0 and lock["answers"] > 500
    assert res.summary["replans"] + res.summary["planner_calls"] > 3 and res.summary["tracks"]["accepted"] > 0
    sil_log = (out_dir / f"{SCENARIO}__sf__position.sil.log").read_text()
    assert "timeouts 0," in sil_log, sil_log[-500:]
    return (out_dir / f"{SCENARIO}__sf__position.trajectory.csv").read_bytes()


@pytest.mark.sil
@pytest.mark.timeout(240)
def test_a_lockstep_run_beside_a_cpu_burner_gives_the_same_trajectory_bit_for_bit(tmp_path):
    first = _run(tmp_path / "a")
    assert first.count(b"\n") == 1 + round(DURATION_S * 10) + 1  # header, t = 0, every 0.1 s
    burner = subprocess.Popen(
        [sys.executable, "-c", "import time\nt = time.monotonic() + 120\nwhile time.monotonic() < t: pass"]
    )
    try:
        loaded = _run(tmp_path / "c")
    finally:
        burner.kill()
        burner.wait(timeout=10)
    assert loaded == first


def test_the_daemon_waits_for_the_counted_track_reports_and_gives_up_a_shortfall_once():
    from guidance_service.daemon.lockstep import LockstepStats, await_tracks

    stats = LockstepStats()
    counts = {"sil": 3, "seaguide": 7}
    assert await_tracks(counts, "sil", 3, 1.0, stats) == 0 and stats.tracks_waits == 0
    assert await_tracks(counts, "sil", 5, 0.01, stats) == 2  # two never came: counted
    assert stats.tracks_timeouts == 1 and stats.tracks_lost == 2
    assert await_tracks(counts, "sil", 5, 0.01, stats) == 0  # not waited for again
    counts["sil"] = 4
    assert await_tracks(counts, "sil", 6, 0.01, stats) == 0
    assert stats.tracks_timeouts == 1


@pytest.mark.sil
@pytest.mark.timeout(180)
def test_a_lockstep_run_in_a_current_with_a_mismatched_plant_reports_both(tmp_path):
    """sil-vessel applies the scenario's [environment] and [plant] (the trajectory differs from the
    still-water run's); the SIL run's report names them and the vessel still arrives."""
    from guidance_service.sim.report import run_summary
    from sil_vessel.harness.run import run_sil_scenario

    text = (REPO / "scenarios" / "thesis" / "02_head_on.toml").read_text()
    text += "\n[environment]\ncurrent_mps = [0.0, 0.05]\n\n[plant]\nmismatch = 0.2\nseed = 2\n"
    scenario = tmp_path / "02_head_on_current.toml"
    scenario.write_text(text)
    res = run_sil_scenario(
        scenario, "sf", "position", speedup=math.inf, out_dir=tmp_path / "out",
        daemon_overrides=LONG_TIMEOUTS_DAEMON, sil_extra_args=("--lockstep-timeout", "30"), lockstep=True,
    )  # fmt: skip
    assert res.run is not None and res.run.reached and not res.run.collision, res.error
    s = run_summary(res.run)
    assert s["environment"]["current_mps"] == [0.0, 0.05]
    assert s["plant_mismatch"]["seed"] == 2 and s["plant_mismatch"]["fraction"] == 0.2
    still = run_sil_scenario(
        REPO / "scenarios" / "thesis" / "02_head_on.toml", "sf", "position", speedup=math.inf,
        out_dir=tmp_path / "still", daemon_overrides=LONG_TIMEOUTS_DAEMON,
        sil_extra_args=("--lockstep-timeout", "30"), lockstep=True,
    )  # fmt: skip
    assert still.run is not None and run_summary(still.run)["environment"] is None
    pushed = next((tmp_path / "out").glob("*.trajectory.csv")).read_bytes()
    calm = next((tmp_path / "still").glob("*.trajectory.csv")).read_bytes()
    assert pushed != calm  # sil-vessel's plant felt them
