"""The AIS bridge core on real sentences (pyais' corpus, tests/data/ais) and hand-made ones: decoding
with checksums enforced, multi-sentence assembly, the static/position merge, "not available"
values, the ITU-R M.1371 report intervals, every reject reason, and fuzzing."""

from __future__ import annotations

import math
from pathlib import Path

import pyais
import pytest
from hypothesis import given
from hypothesis import strategies as st

from guidance_service.ais.decode import MAX_LINE_BYTES, Assembler, Decoded, Rejected
from guidance_service.ais.interval import class_a_interval_s, class_b_interval_s, report_interval_s
from guidance_service.ais.merge import KNOT_MPS, REASONS, BridgeCore, StaticData, position_report
from guidance_service.ais.publish import track_message
from guidance_service.ais.sources import LineQueue, parse_source, tag_block_time_s
from guidance_service.cli import ais_bridge
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned
from guidance_service.wire.codec import decode_track, encode_track
from guidance_service.wire.reports import read_report

DATA = Path(__file__).parent / "data" / "ais"
CORPUS = [DATA / "nmea_data_sample.txt", DATA / "ais_test_messages.txt"]
T0 = 1.7e9
ORIGIN = GeodeticOrigin(63.44, 10.40, 0.0)
POSITION = (1, 2, 3, 18, 19, 27)


def corpus_lines() -> list[bytes]:
    return [ln.strip() for p in CORPUS for ln in p.read_bytes().splitlines() if ln.strip()]


def feed_all(core: BridgeCore, lines: list[bytes]) -> list:
    out = []
    for i, ln in enumerate(lines):
        r = core.feed(ln, T0 + i, float(i) * 0.01)
        if r is not None:
            out.append(r)
    return out


def nmea(fields: dict, *, vdo: bool = False) -> list[bytes]:
    return [
        s.encode() for s in pyais.encode_dict(fields, talker_id="AI", sentence_type="VDO" if vdo else "VDM")
    ]


def one(fields: dict, core: BridgeCore | None = None, **kw) -> tuple[BridgeCore, list]:
    core = core or BridgeCore(**kw)
    return core, feed_all(core, nmea(fields))


def with_checksum(body: bytes) -> bytes:
    cs = 0
    for b in body[1:]:
        cs ^= b
    return body + b"*%02X" % cs


# ------------------------------------------------------------------ the real corpus


def test_every_vessel_with_a_valid_position_is_published_with_pyais_position_and_speed():
    lines = corpus_lines()
    expected: dict[int, tuple[float, float, float, float]] = {}
    for ln in lines:  # pyais' own decode, checksum enforced, single-sentence position reports
        try:
            msg = pyais.decode(ln, error_if_checksum_invalid=True)
        except Exception:
            continue
        if msg.msg_type in POSITION and msg.lat != 91.0 and msg.lon != 181.0 and msg.speed < 102.3:
            expected[msg.mmsi] = (msg.lat, msg.lon, msg.speed, msg.course)
    core = BridgeCore()
    reports = feed_all(core, lines)
    last = {r.mmsi: r for r in reports}
    assert len(expected) >= 60 and set(last) == set(expected)
    for mmsi, (lat, lon, sog_kn, cog) in expected.items():
        r = last[mmsi]
        assert (r.latitude_deg, r.longitude_deg) == (lat, lon)
        if cog < 360.0:
            assert r.speed_over_ground_mps == pytest.approx(sog_kn * KNOT_MPS, rel=1e-12)
            assert r.course_over_ground_deg == cog
        else:  # drifting without a course: reported stationary
            assert sog_kn <= 0.5 and r.speed_over_ground_mps == 0.0
        assert r.source == "ais" and r.time_base == "unix_utc" and r.identity == f"{mmsi:09d}"
    assert core.notices["course_unknown_drifting"] > 0
    # every report is a valid Track the daemon's reader accepts unchanged
    for r in reports:
        back = read_report(encode_track(track_message(r)))
        assert back == r


def test_the_corpus_counters_account_for_every_line():
    lines = corpus_lines()
    core = BridgeCore()
    reports = feed_all(core, lines)
    rej = core.rejected
    assert core.sentences == len(lines)
    assert rej["empty_payload"] == sum(1 for ln in lines if b",,0*2" in ln)
    assert rej["not_ais"] >= 5  # the corrupted lines of ais_test_messages
    assert core.by_type[5] == 1 and core.by_type[4] == 1  # the one complete type 5; a base station
    # lines = single-sentence messages + fragments (held or assembled) + rejected sentences
    multi = sum(1 for ln in lines if ln.startswith(b"!AIVDM,2,"))
    sentence_rejects = sum(v for k, v in rej.items() if k in ("not_ais", "empty_payload", "bad_checksum"))
    assert core.messages + sentence_rejects + multi - 1 == len(lines)
    assert len(reports) == core.reports


def test_a_broken_checksum_is_never_published():
    lines = [ln for ln in corpus_lines() if ln.startswith(b"!AIVDM")]
    broken = []
    for ln in lines:
        head, star, cs = ln.rpartition(b"*")
        broken.append(head + star + b"%02X" % ((int(cs, 16) + 1) % 256))
    core = BridgeCore()
    assert feed_all(core, broken) == []
    assert core.rejected["bad_checksum"] == len(broken) and core.messages == 0
    # and one flipped payload character with the old checksum
    good = b"!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23"
    core = BridgeCore()
    assert feed_all(core, [good.replace(b"13HOI", b"13HOJ")]) == []
    assert core.rejected["bad_checksum"] == 1
    assert len(feed_all(core, [good])) == 1


# ------------------------------------------------------------------ merge and not-available values


def test_static_data_of_type_5_is_merged_into_later_position_reports():
    core = BridgeCore()
    feed_all(core, nmea({"type": 5, "mmsi": 257000001, "to_bow": 30, "to_stern": 10, "to_port": 4,
                         "to_starboard": 6, "shipname": "TESTER", "ship_type": 70}))  # fmt: skip
    _, [r] = one({"type": 1, "mmsi": 257000001, "lat": 63.4, "lon": 10.4, "speed": 5.0, "course": 90.0,
                  "heading": 91}, core)  # fmt: skip
    assert (r.length_m, r.beam_m) == (40.0, 10.0) and r.heading_deg == 91.0
    assert core.static[257000001] == StaticData(40.0, 10.0, "TESTER", 70)


def test_type_24_parts_a_and_b_and_type_19_carry_the_static_data():
    core = BridgeCore()
    feed_all(core, nmea({"type": 24, "partno": 0, "mmsi": 257000002, "shipname": "SMALL ONE"}))
    feed_all(core, nmea({"type": 24, "partno": 1, "mmsi": 257000002, "ship_type": 37, "to_bow": 5,
                         "to_stern": 3, "to_port": 1, "to_starboard": 2}))  # fmt: skip
    assert core.static[257000002] == StaticData(8.0, 3.0, "SMALL ONE", 37)
    _, [r] = one({"type": 18, "mmsi": 257000002, "lat": 63.0, "lon": 10.0, "speed": 1.0, "course": 10.0,
                  "heading": 511, "cs": 1}, core)  # fmt: skip
    assert (r.length_m, r.beam_m, r.heading_deg, r.navigational_status) == (8.0, 3.0, None, 15)
    assert r.report_interval_s == 180.0  # class B CS at <= 2 kn
    _, [r19] = one({"type": 19, "mmsi": 257000003, "lat": 63.0, "lon": 10.0, "speed": 6.0, "course": 10.0,
                    "to_bow": 12, "to_stern": 8, "to_port": 3, "to_starboard": 3}, core)  # fmt: skip
    assert (r19.length_m, r19.beam_m, r19.report_interval_s) == (20.0, 6.0, 30.0)


def test_an_auxiliary_craft_sends_no_dimensions_in_type_24b():
    core = BridgeCore()
    feed_all(core, nmea({"type": 24, "partno": 1, "mmsi": 982570001, "ship_type": 37,
                         "mothership_mmsi": 257000001}))  # fmt: skip
    assert core.static[982570001] == StaticData(0.0, 0.0, "", 37)


def test_not_available_heading_and_rate_of_turn_are_absent_not_numbers():
    _, [r] = one({"type": 1, "mmsi": 257000004, "lat": 63.4, "lon": 10.4, "speed": 3.0, "course": 45.0,
                  "heading": 511, "turn": -128})  # fmt: skip
    assert r.heading_deg is None and r.rate_of_turn_dps is None
    t = track_message(r)
    assert not t.HasField("heading_deg") and not t.HasField("rate_of_turn_dps") and t.mmsi == 257000004
    for turn in (127, -127):  # turning, no turn indicator: not a number either
        _, [r] = one({"type": 1, "mmsi": 257000004, "lat": 63.4, "lon": 10.4, "speed": 3.0, "course": 45.0,
                      "turn": turn})  # fmt: skip
        assert r.rate_of_turn_dps is None


def test_rate_of_turn_is_degrees_per_second_of_pyais_degrees_per_minute():
    line = nmea({"type": 1, "mmsi": 257000005, "lat": 63.4, "lon": 10.4, "speed": 3.0, "course": 45.0,
                 "turn": 20.0})  # fmt: skip
    turn_dpm = pyais.decode(line[0]).turn
    _, [r] = one({"type": 1, "mmsi": 257000005, "lat": 63.4, "lon": 10.4, "speed": 3.0, "course": 45.0,
                  "turn": 20.0})  # fmt: skip
    assert r.rate_of_turn_dps == pytest.approx(turn_dpm / 60.0) and r.rate_of_turn_dps > 0
    assert r.report_interval_s == pytest.approx(10.0 / 3.0)  # class A, changing course, < 14 kn


def test_course_not_available_at_rest_is_zero_and_the_north_east_come_from_the_origin():
    _, [r] = one({"type": 1, "mmsi": 257000006, "lat": 63.45, "lon": 10.41, "speed": 0.0, "course": 360.0},
                 origin=ORIGIN)  # fmt: skip
    assert r.course_over_ground_deg == 0.0 and r.speed_over_ground_mps == 0.0
    n, e = geodetic_to_ned(ORIGIN, r.latitude_deg, r.longitude_deg)
    assert (r.north_m, r.east_m) == pytest.approx((n, e)) and 1000.0 < r.north_m < 1200.0


def test_type_27_long_range_reports_use_their_own_not_available_codes():
    _, [r] = one({"type": 27, "mmsi": 257000007, "lat": 63.4, "lon": 10.4, "speed": 12, "course": 200})
    assert r.speed_over_ground_mps == pytest.approx(12 * KNOT_MPS) and r.course_over_ground_deg == 200.0
    assert r.report_interval_s == 180.0
    core, out = one({"type": 27, "mmsi": 257000007, "lat": 63.4, "lon": 10.4, "speed": 63, "course": 200})
    assert out == [] and core.rejected["no_speed"] == 1


# ------------------------------------------------------------------ report intervals (ITU-R M.1371-5)


@pytest.mark.parametrize(
    ("sog", "status", "turning", "want"),
    [
        (0.0, 1, False, 180.0), (2.9, 5, False, 180.0), (3.1, 1, False, 10.0), (0.0, 0, False, 10.0),
        (13.9, 0, False, 10.0), (13.9, 0, True, 10.0 / 3.0), (14.1, 0, False, 6.0), (14.1, 0, True, 2.0),
        (23.1, 0, False, 2.0), (30.0, 0, True, 2.0),
    ],
)  # fmt: skip
def test_class_a_intervals_follow_table_1(sog, status, turning, want):
    assert class_a_interval_s(sog, status, turning) == pytest.approx(want)


@pytest.mark.parametrize(
    ("sog", "cs", "want"),
    [(1.9, True, 180.0), (2.1, True, 30.0), (25.0, True, 30.0), (1.9, False, 180.0), (10.0, False, 30.0),
     (15.0, False, 15.0), (24.0, False, 5.0)],
)  # fmt: skip
def test_class_b_intervals_follow_table_2(sog, cs, want):
    assert class_b_interval_s(sog, cs) == want


def test_only_position_types_have_an_interval():
    assert report_interval_s(27, 10.0) == 180.0 and report_interval_s(19, 10.0) == 30.0
    with pytest.raises(ValueError, match="not a position report"):
        report_interval_s(5, 1.0)


# ------------------------------------------------------------------ every reject reason


POS = {"type": 1, "mmsi": 257000010, "lat": 63.4, "lon": 10.4, "speed": 4.0, "course": 30.0}


def _reason(lines: list[bytes], core: BridgeCore | None = None, step_s: float = 0.01) -> dict[str, int]:
    core = core or BridgeCore(max_pending=2, fragment_timeout_s=1.0)
    for i, ln in enumerate(lines):
        assert core.feed(ln, T0, i * step_s) is None
    core.expire(len(lines) * step_s)
    return {k: v for k, v in core.rejected.items() if v}


def _body(line: bytes) -> bytes:
    return line.rpartition(b"*")[0]


def _type24_part(partno: int) -> bytes:
    """A type 24 sentence with its 2-bit part number (bits 38-39) set to ``partno``."""
    line = nmea({"type": 24, "partno": 1, "mmsi": 257000012})[0]
    fields = _body(line).split(b",")
    vals = [(c - 48) - 8 * (c - 48 > 40) for c in fields[5]]
    bits = "".join(f"{v:06b}" for v in vals)
    bits = bits[:38] + f"{partno:02b}" + bits[40:]
    chars = bytes(
        v + 48 if v < 40 else v + 56 for v in (int(bits[i : i + 6], 2) for i in range(0, len(bits), 6))
    )
    return with_checksum(b",".join([*fields[:5], chars, fields[6]]))


def test_every_sentence_reason_has_a_hand_made_example():
    pos = nmea(POS)[0]
    two = nmea({"type": 5, "mmsi": 257000011, "shipname": "X"})
    cases = {
        "too_long": [b"!" + b"A" * MAX_LINE_BYTES],
        "not_ascii": ["!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23é".encode()],
        "malformed": [with_checksum(b"!AIVDM,1,1,A"), with_checksum(b"!AIVDM,3,4,,A,13HOI,0")],
        "not_ais": [b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47", b"hello"],
        "bad_checksum": [_body(pos) + b"*00", b"\\c:1671533231*00\\" + pos],
        "empty_payload": [b"!AIVDM,1,1,,B,,0*25"],
        "fragment_orphan": [two[1]],
        "too_short": [with_checksum(b"!AIVDM,1,1,,A,13HOI:0P00,0")],
        "decode_error": [_type24_part(2)],
    }
    for reason, lines in cases.items():
        assert set(_reason(lines)) == {reason}, reason


def test_fragment_timeout_and_overflow_are_counted():
    firsts = [nmea({"type": 5, "mmsi": 257000020 + i, "shipname": "X"}, vdo=False)[0] for i in range(3)]
    seqd = [with_checksum(_body(f).replace(b",2,1,0,", b",2,1,%d," % i)) for i, f in enumerate(firsts)]
    assert _reason(seqd) == {"fragment_overflow": 1}  # max_pending 2: the first group is pushed out
    core = BridgeCore(fragment_timeout_s=1.0)
    core.feed(firsts[0], T0, 0.0)
    assert core.assembler.pending == 1 and core.expire(0.5) == 0 and core.expire(1.5) == 1
    assert core.rejected["fragment_timeout"] == 1
    # the second half arriving after the timeout is an orphan, and nothing is published
    assert core.feed(nmea({"type": 5, "mmsi": 257000020, "shipname": "X"})[1], T0, 2.0) is None
    assert core.rejected["fragment_orphan"] == 1


def test_a_complete_two_sentence_message_is_assembled_across_other_traffic():
    a, b = nmea({"type": 5, "mmsi": 257000030, "shipname": "TWO PARTS", "to_bow": 3, "to_stern": 2})
    core = BridgeCore()
    assert core.feed(a, T0, 0.0) is None
    assert core.feed(nmea(POS)[0], T0, 0.1) is not None
    assert core.feed(b, T0, 0.2) is None and core.static[257000030].name == "TWO PARTS"


@pytest.mark.parametrize(
    ("fields", "reason", "kw"),
    [
        ({**POS, "mmsi": 0}, "bad_mmsi", {}),
        ({**POS, "mmsi": 1_000_000_001}, "bad_mmsi", {}),
        ({**POS, "lat": 91.0}, "no_position", {}),
        ({**POS, "lon": 181.0}, "no_position", {}),
        ({**POS, "lat": -91.0}, "bad_position", {}),
        ({**POS, "speed": 102.3}, "no_speed", {}),
        ({**POS, "course": 360.0, "speed": 5.0}, "no_course", {}),
        ({**POS, "lat": 60.0}, "too_far", {"origin": ORIGIN, "max_range_m": 50_000.0}),
    ],
)
def test_every_message_reason_has_a_hand_made_example(fields, reason, kw):
    core, out = one(fields, **kw)
    assert out == [] and {k: v for k, v in core.rejected.items() if v} == {reason: 1}


def test_static_data_with_a_bad_mmsi_is_counted_not_stored():
    core = BridgeCore()
    feed_all(core, nmea({"type": 5, "mmsi": 0, "shipname": "NOBODY"}))
    assert core.rejected["bad_mmsi"] == 1 and not core.static


def test_own_vessel_vdo_is_not_published():
    core = BridgeCore()
    assert feed_all(core, nmea(POS, vdo=True)) == [] and core.rejected["own_vessel"] == 1


def test_within_range_is_published_and_range_needs_an_origin():
    _, out = one({**POS, "lat": 63.5}, origin=ORIGIN, max_range_m=50_000.0)
    assert len(out) == 1
    with pytest.raises(ValueError, match="origin"):
        BridgeCore(max_range_m=1000.0)


def test_the_reasons_are_unique_and_the_assembler_never_raises_on_junk():
    assert len(set(REASONS)) == len(REASONS)
    a = Assembler()
    assert isinstance(a.feed(b"\\\\\\", 0.0), Rejected | type(None))


# ------------------------------------------------------------------ fuzzing


@given(st.binary(max_size=200))
def test_random_bytes_never_raise_and_never_publish_a_bad_track(data):
    core = BridgeCore()
    for ln in data.split(b"\n"):
        r = core.feed(ln, T0, 0.0)
        if r is not None:
            decode_track(encode_track(track_message(r)))


@given(st.sampled_from(corpus_lines()), st.integers(0, 80), st.integers(0, 127))
def test_mutated_real_sentences_with_a_recomputed_checksum_never_raise(line, pos, byte):
    body = bytearray(_body(line))
    if not body:
        return
    body[pos % len(body)] = byte
    core = BridgeCore()
    r = core.feed(with_checksum(bytes(body)), T0, 0.0)
    if r is not None:
        t = decode_track(encode_track(track_message(r)))
        assert math.isfinite(t.speed_over_ground_mps) and -90.0 <= t.latitude_deg <= 90.0
        assert t.speed_over_ground_mps < 102.3 * KNOT_MPS


def test_position_report_is_a_pure_function_of_the_message():
    msg = pyais.decode(nmea(POS)[0])
    a = position_report(1, msg, T0, StaticData(5.0, 2.0))
    b = position_report(1, msg, T0, StaticData(5.0, 2.0))
    assert a == b and not isinstance(a, Rejected) and a.length_m == 5.0
    d = Assembler().feed(nmea(POS)[0], 0.0)
    assert isinstance(d, Decoded) and d.msg_type == 1 and not d.own


# ------------------------------------------------------------------ edges: specs, queue, config


@pytest.mark.parametrize(
    "text",
    ["udp:127.0.0.1:10110", "tcp:localhost:5631", "serial:/dev/ttyUSB0,38400", "file:x.nmea", "udp:[::1]:0"],
)
def test_source_specs_parse(text):
    assert parse_source(text).kind == text.split(":")[0]


@pytest.mark.parametrize(
    "text", ["udp:10110", "tcp:h:0", "serial:/dev/x,12", "http:x", "file:", "udp:h:99999"]
)
def test_bad_source_specs_are_refused(text):
    with pytest.raises(ValueError, match="NMEA source"):
        parse_source(text)


def test_tag_block_time_and_the_bounded_queue():
    assert tag_block_time_s(b"\\s:r,c:1671533231*00\\!AIVDM,...") == 1671533231.0
    assert tag_block_time_s(b"\\c:1671533231500*00\\!AIVDM") == pytest.approx(1671533231.5)
    assert tag_block_time_s(b"!AIVDM,1,1") is None
    q = LineQueue(2)
    for i in range(4):
        q.put(b"x%d" % i, 0.0, 0.0)
    assert [x[0] for x in q.get_all(0.0)] == [b"x0", b"x1"] and q.dropped == 2


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--nmea", "bogus:1"], "sources[0]"),
        (["--origin", "63"], "--origin"),
        (["--max-range-km", "10"], "needs origin_deg"),
        (["--zenoh-listen", "tcp/10.1.2.3:7447"], "not loopback"),
    ],
)
def test_bad_flags_exit_2_with_one_line_naming_the_key(argv, words, capsys):
    assert ais_bridge.main([*argv, "--check-config"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("ais-bridge: error:") and words in err and "\n" not in err


def test_the_example_config_is_valid_and_complete(capsys):
    root = Path(__file__).resolve().parents[1]
    assert ais_bridge.main(["--config", str(root / "deploy" / "ais-bridge.toml"), "--check-config"]) == 0
    out = capsys.readouterr().out
    assert '"sources"' in out and '"zenoh"' in out


def test_feed_many_gives_the_reports_and_counts_of_feed_one_by_one():
    lines = corpus_lines() + nmea({**POS, "lat": 60.0}) + nmea({**POS, "mmsi": 257000099, "lat": 63.5})
    items = [(ln, T0 + i, i * 0.01) for i, ln in enumerate(lines)]
    a = BridgeCore(origin=ORIGIN, max_range_m=3000_000.0)
    one_by_one = [r for ln, u, m in items if (r := a.feed(ln, u, m)) is not None]
    b = BridgeCore(origin=ORIGIN, max_range_m=3000_000.0)
    batched = [r for i in range(0, len(items), 7) for r in b.feed_many(items[i : i + 7])]
    assert len(batched) == len(one_by_one) > 40
    for x, y in zip(batched, one_by_one, strict=True):
        assert x._replace(north_m=0.0, east_m=0.0) == y._replace(north_m=0.0, east_m=0.0)
        assert (x.north_m, x.east_m) == pytest.approx((y.north_m, y.east_m), abs=1e-6)
    assert a.rejected == b.rejected and a.rejected["too_far"] > 0 and a.reports == b.reports == len(batched)
