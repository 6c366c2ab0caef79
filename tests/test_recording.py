"""MCAP recordings: the writer (schemas embedded, one channel per key, bad samples counted) read back
with the ``mcap`` reader, a Zenoh session's own puts recorded, and the replay's refusals."""

from __future__ import annotations

import json
import socket

import pytest

from guidance_service.bus.session import open_session
from guidance_service.recording.mcap_writer import McapRecorder, ZenohRecorder, message_class_for_key
from guidance_service.recording.replay import read_recording, replay_messages
from guidance_service.wire import telemetry_pb2 as pb
from guidance_service.wire.track_pb2 import Track

mcap_reader = pytest.importorskip("mcap.reader")


def _summary(path):
    with open(path, "rb") as f:
        s = mcap_reader.make_reader(f).get_summary()
    schemas = {s.schemas[c.schema_id].name for c in s.channels.values()}
    counts = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
    return schemas, counts


def test_keys_map_to_their_messages():
    assert message_class_for_key("seaguide/tracks/ais/257000001") is Track
    assert message_class_for_key("seaguide/vessels/cse1/plan") is pb.Plan
    assert message_class_for_key("seaguide/vessels/cse1/health") is pb.Health
    for key in ("seaguide/tracks/ais", "seaguide/vessels/cse1/nope", "other/x/y", "seaguide/tracks/a/b/c"):
        assert message_class_for_key(key) is None


def test_the_writer_embeds_schemas_and_counts_what_it_skips(tmp_path):
    path = tmp_path / "r.mcap"
    rec = McapRecorder(str(path), metadata={"config": {"json": "{}"}})
    t = Track(source="ais", mmsi=257000001, timestamp_s=1.0)
    assert rec.write("seaguide/tracks/ais/257000001", t.SerializeToString(), 5)
    assert rec.write("seaguide/tracks/ais/257000001", t.SerializeToString(), 6)
    assert rec.write("seaguide/vessels/cse1/plan", pb.Plan(vessel_id="cse1").SerializeToString(), 7)
    assert not rec.write("unknown/key", b"x")
    assert not rec.write("seaguide/vessels/cse1/plan", b"\xff\xff\xff")  # not a Plan
    rec.close()
    rec.close()
    assert not rec.write("seaguide/vessels/cse1/plan", b"")  # closed: counted
    assert (rec.written, rec.skipped) == (3, 3)
    schemas, counts = _summary(path)
    assert schemas == {"seaguide.v1.Track", "seaguide.v1.Plan"}
    assert counts == {"seaguide/tracks/ais/257000001": 2, "seaguide/vessels/cse1/plan": 1}
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        (meta,) = list(reader.iter_metadata())
        assert meta.name == "config" and meta.metadata == {"json": "{}"}
    with open(path, "rb") as f:
        times = [m.log_time for _, _, m in mcap_reader.make_reader(f).iter_messages(log_time_order=True)]
    assert times == [5, 6, 7]
    # the protobuf decoder of mcap-protobuf-support reads it with the embedded schema alone
    from mcap_protobuf.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [
            m.mmsi for _, _, _, m in reader.iter_decoded_messages(topics=["seaguide/tracks/ais/257000001"])
        ]
    assert decoded == [257000001, 257000001]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_session_records_its_own_puts(tmp_path):
    pytest.importorskip("zenoh")
    import time

    session = open_session("peer", [f"tcp/127.0.0.1:{_port()}"], [])
    try:
        rec = ZenohRecorder(session, McapRecorder(str(tmp_path / "z.mcap")), ["seaguide/**"])
        pub = session.declare_publisher("seaguide/vessels/cse1/health")
        for _ in range(3):
            pub.put(pb.Health(vessel_id="cse1").SerializeToString())
        session.put("seaguide/other", b"junk")
        t_end = time.monotonic() + 5.0
        while rec.recorder.written + rec.recorder.skipped < 4 and time.monotonic() < t_end:
            time.sleep(0.01)
        rec.close()
    finally:
        session.close()
    assert (rec.recorder.written, rec.recorder.skipped) == (3, 1)
    assert _summary(tmp_path / "z.mcap")[1] == {"seaguide/vessels/cse1/health": 3}


def test_replay_refuses_a_file_that_is_not_a_daemon_recording(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not mcap")
    with pytest.raises(ValueError, match="not an MCAP file"):
        read_recording(str(bad))
    no_config = tmp_path / "y.mcap"
    McapRecorder(str(no_config)).close()
    with pytest.raises(ValueError, match="no 'config' metadata"):
        read_recording(str(no_config))


def test_replay_without_plans_has_no_decisions():
    res = replay_messages(json.dumps({}), [("seaguide/vessels/cse1/health", pb.Health())])
    assert res.decisions == [] and res.messages == {"Health": 1} and res.reproduced == 0
