"""guidance-service configuration: one TOML file, typed, every key documented, one-line errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from guidance_service.allocation import max_generalised_forces
from guidance_service.daemon import main as dmain
from guidance_service.daemon.config import (
    DaemonConfig,
    config_from_mapping,
    config_keys,
    example_toml,
    load_config,
    parse_override,
    resolve,
    table_names,
    to_toml,
)
from guidance_service.mavlink.endpoint import check_connection_string
from guidance_service.params.schema import ParamError, describe

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "deploy" / "guidance-service.example.toml"


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "cfg.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_defaults_round_trip_through_the_printed_toml():
    cfg = resolve(load_config(None))
    again = config_from_mapping(tomllib.loads(to_toml(cfg)))
    assert again == cfg


def test_every_key_is_documented():
    rows = describe(DaemonConfig)
    assert len(rows) > 100
    assert [r[0] for r in rows if not r[3].strip()] == []


def test_example_file_parses_and_lists_every_daemon_key():
    text = EXAMPLE.read_text(encoding="utf-8")
    cfg = config_from_mapping(tomllib.loads(text))
    assert cfg == DaemonConfig()
    for table in ("mavlink", "control", "mission", "replan", "timeouts", "clock", "telemetry", "logging"):
        assert f"[{table}]" in text
    own = [k for k in config_keys() if k.split(".")[0] not in ("guidance", "tracks", "zenoh", "workspace")]
    for key in own:
        assert f"\n{key.rsplit('.', 1)[-1]} = " in text, key


def test_example_file_is_the_generated_one_for_the_daemons_own_tables():
    # the planner/encounter/track tables belong to other packages and may gain keys (the example
    # then still parses, with their defaults); the daemon's own tables must match the generator
    def own(text: str) -> dict:
        data = tomllib.loads(text)
        return {k: v for k, v in data.items() if k not in ("guidance", "tracks", "zenoh", "workspace")}

    assert own(EXAMPLE.read_text(encoding="utf-8")) == own(example_toml())


def test_table_names_cover_the_issue_topics():
    names = set(table_names())
    for t in ("mavlink", "control", "guidance", "guidance.nf", "guidance.sf", "guidance.encounter"):
        assert t in names
    for t in ("workspace", "mission", "zenoh", "tracks", "timeouts", "logging", "origin"):
        assert t in names


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("bogus = 1\n", "bogus"),
        ("[mavlink]\nurl = 'udp:nowhere'\n", "mavlink.url"),
        ("[mavlink]\nsystem_id = 0\n", "mavlink.system_id"),
        ("[mavlink]\nsigning_allow_unsigned = ['NOPE']\n", "mavlink.signing_allow_unsigned[0]"),
        ("[control]\nsetpoint_mode = 'velocity'\n", "control.setpoint_mode"),
        ("[control]\nsetpoint_mode = 'thrust'\nrate_hz = 15.0\n", "control.rate_hz"),
        ("[control]\nmax_forces_n = [1.0, 2.0]\n", "control.max_forces_n"),
        ("[control.backstepping]\nspeed_mps = 0.3\n", "control.backstepping.speed_mps"),
        ("[control.backstepping]\nk1 = [1.0, 1.0]\n", "control.backstepping.k1"),
        ("[guidance]\nmethod = 'astar'\n", "guidance.method"),
        ("[guidance.nf]\nkappa = -1.0\n", "guidance.nf.kappa"),
        ("[guidance.encounter]\nsafety_distance_m = 'far'\n", "guidance.encounter.safety_distance_m"),
        ("[mission]\nwaypoints_m = [[30.0, 0.0]]\n", "mission.waypoints_m[0]"),
        ("[mission]\nwaypoints_m = []\n", "mission.waypoints_m"),
        ("[mission]\nsource = 'gcs'\n", "mission.source"),
        ("[zenoh]\nlisten = ['tcp/10.0.0.1:7447']\n", "zenoh.listen[0]"),
        ("[zenoh]\nmode = 'client'\n", "zenoh.connect"),
        ("[tracks]\nkey_prefix = 'a//b'\n", "tracks.key_prefix"),
        ("[timeouts]\ntelemetry_s = 0.0\n", "timeouts.telemetry_s"),
        ("[clock]\nsource = 'gps'\n", "clock.source"),
        ("[logging]\nlevel = 'loud'\n", "logging.level"),
        ("vessel_id = 'a/b'\n", "vessel_id"),
        ("[workspace]\ncells = [1, 100]\n", "workspace.cells[0]"),
    ],
)
def test_bad_keys_and_values_raise_one_line_naming_the_key(tmp_path, text, key):
    with pytest.raises(ParamError) as info:
        load_config(write(tmp_path, text))
    assert info.value.key == key
    assert str(info.value).startswith(key)
    assert "\n" not in str(info.value)


def test_cli_bad_config_prints_one_line_and_exits_2(tmp_path, capsys):
    p = write(tmp_path, "[control]\nrate_hz = 'fast'\n")
    assert dmain.main(["--check-config", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "control.rate_hz" in err[0]
    assert dmain.main(["--config", str(p)]) == 2


def test_cli_invalid_toml_and_missing_file_exit_2(tmp_path, capsys):
    p = write(tmp_path, "[control\n")
    assert dmain.main(["--check-config", str(p)]) == 2
    assert dmain.main(["--check-config", str(tmp_path / "absent.toml")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2 and "invalid TOML" in lines[0] and "file not found" in lines[1]


def test_cli_check_config_prints_the_effective_configuration_with_overrides(tmp_path, capsys):
    p = write(tmp_path, "vessel_id = 'boat7'\n[mavlink]\nurl = 'udpout:127.0.0.1:14550'\n")
    argv = [
        "--check-config", str(p), "--mavlink", "tcp:127.0.0.1:5760",
        "--zenoh-listen", "tcp/127.0.0.1:7447", "--zenoh-listen", "tcp/[::1]:7448",
        "--set", "control.setpoint_mode=thrust", "--set", "guidance.nf.kappa=2.5",
    ]  # fmt: skip
    assert dmain.main(argv) == 0
    out = tomllib.loads(capsys.readouterr().out)
    assert out["vessel_id"] == "boat7"
    assert out["mavlink"]["url"] == "tcp:127.0.0.1:5760"
    assert out["zenoh"]["listen"] == ["tcp/127.0.0.1:7447", "tcp/[::1]:7448"]
    assert out["control"]["setpoint_mode"] == "thrust"
    assert out["guidance"]["nf"]["kappa"] == 2.5
    # derived values are filled in: the CSE1 maxima and the own id filtered from the tracks
    assert out["control"]["max_forces_n"] == pytest.approx(list(max_generalised_forces()), abs=1e-5)
    assert "boat7" in out["tracks"]["own_ids"]


def test_cli_flag_errors_name_the_flag(tmp_path, capsys):
    p = write(tmp_path, "")
    assert dmain.main(["--check-config", str(p), "--mavlink", "bogus"]) == 2
    assert dmain.main(["--check-config", str(p), "--zenoh-listen", "tcp/8.8.8.8:7447"]) == 2
    assert dmain.main(["--check-config", str(p), "--set", "nokey"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith("guidance-service: error: --mavlink (mavlink.url")
    assert "--zenoh-listen (zenoh.listen[0]" in lines[1]
    assert "KEY=VALUE" in lines[2]


def test_missing_signing_key_file_exits_2(tmp_path, capsys):
    p = write(tmp_path, f"[mavlink]\nsigning_key_file = '{tmp_path / 'none.key'}'\n")
    assert dmain.main(["--check-config", str(p)]) == 2
    assert "mavlink.signing_key_file" in capsys.readouterr().err


def test_parse_override_reads_toml_values_or_bare_strings():
    assert parse_override("a.b=3") == ("a.b", 3)
    assert parse_override("a=[1, 2.5]") == ("a", [1, 2.5])
    assert parse_override("a=true") == ("a", True)
    assert parse_override('a="x y"') == ("a", "x y")
    assert parse_override("a=/tmp/state.json") == ("a", "/tmp/state.json")
    with pytest.raises(ValueError):
        parse_override("a..b=1")


@pytest.mark.parametrize(
    "url", ["udpout:127.0.0.1:14550", "udpin:0.0.0.0:14550", "tcp:127.0.0.1:5760", "/dev/ttyACM0,115200"]
)
def test_mavlink_urls_of_real_autopilots_are_accepted(url):
    assert check_connection_string(url) == url


def test_controller_takes_the_guidance_path_speed():
    cfg = load_config(None, {"guidance.speed_mps": 0.3, "control.backstepping.end_speed_mps": 0.5})
    c = cfg.controller
    assert c.speed_mps == 0.3
    assert c.end_speed_mps == 0.3  # capped at the path speed


def test_the_fleet_router_config_is_a_loopback_router_without_scouting():
    import ipaddress
    import json

    import zenoh

    cfg = zenoh.Config.from_file(str(ROOT / "deploy" / "zenoh-router.json5"))
    assert json.loads(cfg.get_json("mode")) == "router"
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("scouting/gossip/enabled")) is False
    for ep in json.loads(cfg.get_json("listen/endpoints")):
        host = ep.split("/", 1)[1].rsplit(":", 1)[0]
        assert ipaddress.ip_address(host).is_loopback


def test_the_systemd_unit_runs_the_daemon_with_a_config_and_stops_it_with_sigterm():
    text = (ROOT / "deploy" / "guidance-service.service").read_text(encoding="utf-8")
    assert "ExecStart=/opt/seaguide/.venv/bin/guidance-service --config " in text
    assert "KillSignal=SIGTERM" in text and "RestartPreventExitStatus=2" in text


def test_the_systemd_unit_gives_numba_a_writable_cache_under_a_read_only_install():
    text = (ROOT / "deploy" / "guidance-service.service").read_text(encoding="utf-8")
    assert "ProtectSystem=strict" in text
    assert "CacheDirectory=seaguide" in text
    assert "Environment=NUMBA_CACHE_DIR=/var/cache/seaguide/numba" in text


def test_the_disturbance_estimate_is_a_control_backstepping_key():
    from guidance_service.daemon.config import config_from_mapping as _from

    on = _from({"control": {"setpoint_mode": "thrust", "backstepping": {"disturbance_estimate": True}}})
    off = _from({"control": {"setpoint_mode": "thrust"}})
    assert on.control.backstepping.controller(0.2).disturbance_estimate is True
    assert off.control.backstepping.controller(0.2).disturbance_estimate is False
