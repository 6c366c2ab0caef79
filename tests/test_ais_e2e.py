"""End to end over loopback: real AIS sentences over UDP -> ``ais-bridge`` (a child process) -> Zenoh
-> ``guidance-service`` (a child process) accepts them as tracks and forwards them to a fake
MAVLink peer as AIS_VESSEL; the bridge's MCAP recording lists its schema and message counts."""

from __future__ import annotations

import json
import os
import re
import socket
import sys
import time
from pathlib import Path

import pyais
import pytest

from guidance_service.ais.merge import KNOT_MPS
from guidance_service.wire.track_pb2 import Track
from sil_vessel.harness.procs import ZENOH_LISTENING, Proc, free_port

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil

pytest.importorskip("zenoh")
pytest.importorskip("mcap")

DATA = Path(__file__).parent / "data" / "ais"


def one_report_per_vessel() -> dict[int, tuple[bytes, object]]:
    """The first valid single-sentence position report of each MMSI of the corpus (checked by pyais)."""
    out: dict[int, tuple[bytes, object]] = {}
    for ln in (DATA / "nmea_data_sample.txt").read_bytes().splitlines():
        try:
            m = pyais.decode(ln, error_if_checksum_invalid=True)
        except Exception:
            continue
        if m.msg_type in (1, 2, 3, 18) and m.course < 360.0 and m.speed < 102.3 and m.mmsi not in out:
            out[m.mmsi] = (ln, m)
    return out


def _daemon_config(tmp_path: Path, mav_port: int) -> Path:
    cfg = tmp_path / "daemon.toml"
    cfg.write_text(
        f"""
vessel_id = "cse1"
[mavlink]
url = "udpout:127.0.0.1:{mav_port}"
[clock]
source = "wall"
time_base = "unix_utc"
[zenoh]
listen = ["tcp/127.0.0.1:0"]
[ais_out]
max_targets = 200
max_rate_hz = 500.0
period_s = 1.0
[logging]
summary_file = "{tmp_path / "summary.json"}"
""",
        encoding="utf-8",
    )
    return cfg


def test_nmea_over_udp_reaches_the_daemon_as_tracks_and_the_gcs_as_ais_vessel(tmp_path):
    vessels = one_report_per_vessel()
    assert len(vessels) >= 40
    mav_port = free_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{mav_port}", source_system=1, source_component=1)
    daemon = Proc(
        "guidance-service",
        [
            sys.executable,
            "-m",
            "guidance_service.daemon.main",
            "--config",
            str(_daemon_config(tmp_path, mav_port)),
        ],
        tmp_path / "daemon.log",
    )
    bridge = None
    try:
        m = daemon.wait_for(ZENOH_LISTENING, 60)
        assert m, daemon.text()
        mcap_path = tmp_path / "bridge.mcap"
        bridge = Proc(
            "ais-bridge",
            [sys.executable, "-m", "guidance_service.cli.ais_bridge", "--nmea", "udp:127.0.0.1:0",
             "--zenoh-connect", m.group(1), "--record-mcap", str(mcap_path), "--origin", "63.44,10.40"],
            tmp_path / "bridge.log",
        )  # fmt: skip
        ready = bridge.wait_for(r"ready: udp=127\.0\.0\.1:(\d+)", 30)
        assert ready, bridge.text()
        time.sleep(1.0)  # the bridge's Zenoh session reaches the daemon
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            lines = [ln for ln, _ in vessels.values()]
            for i in range(0, len(lines), 10):  # datagrams of up to 10 sentences, as receivers send
                s.sendto(b"\r\n".join(lines[i : i + 10]) + b"\r\n", ("127.0.0.1", int(ready.group(1))))
            s.sendto(
                b"!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*00\r\n", ("127.0.0.1", int(ready.group(1)))
            )
        got: dict[int, object] = {}
        t_end = time.monotonic() + 20.0
        while time.monotonic() < t_end and set(got) != set(vessels):
            msg = gcs.recv_match(type="AIS_VESSEL", blocking=True, timeout=0.5)
            if msg is not None:
                got[msg.MMSI] = msg
        assert set(got) == set(vessels), (sorted(set(vessels) - set(got))[:5], daemon.text()[-2000:])
        for mmsi, msg in got.items():
            m_ = vessels[mmsi][1]
            assert abs(msg.lat / 1e7 - m_.lat) < 2e-3 and abs(msg.lon / 1e7 - m_.lon) < 4e-3, mmsi
            assert msg.velocity == round(m_.speed * KNOT_MPS * 100.0)
            assert round(m_.course * 100.0) % 36000 == msg.COG or m_.speed == 0.0
            assert msg.flags & 4 and msg.tslc < 30
            assert msg.heading == (36000 if m_.heading == 511 else m_.heading * 100)
    finally:
        if bridge is not None:
            assert bridge.stop() == 0, bridge.text()
        assert daemon.stop() == 0, daemon.text()
        gcs.close()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["tracks"]["accepted"] == len(vessels), summary["tracks"]
    assert not any(summary["tracks"]["rejected"].values()), summary["tracks"]
    assert summary["ais_out"]["sent"] >= len(vessels) and summary["ais_out"]["errors"] == 0
    line = re.search(r"^summary (\{.*\})$", bridge.text(), re.M)
    assert line, bridge.text()
    counts = json.loads(line.group(1))
    assert counts["published"] == len(vessels) and counts["rejected"]["bad_checksum"] == 1
    # the recording: one channel per vessel, the Track schema embedded
    from mcap.reader import make_reader

    with open(mcap_path, "rb") as f:
        summ = make_reader(f).get_summary()
    assert summ is not None
    schemas = {s.name for s in summ.schemas.values()}
    assert schemas == {"seaguide.v1.Track"}
    per_channel = summ.statistics.channel_message_counts
    topics = {summ.channels[c].topic: n for c, n in per_channel.items()}
    assert topics == {f"seaguide/tracks/ais/{mmsi:09d}": 1 for mmsi in vessels}
    with open(mcap_path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            t = Track.FromString(message.data)
            assert channel.topic.endswith(f"{t.mmsi:09d}") and t.source == "ais"
