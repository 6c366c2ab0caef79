"""Real ground-station clients see the daemon's AIS targets: ``guidance-service`` plans against the
SIL's traffic and forwards its tracks as AIS_VESSEL (301) to the vessel link; ``sil-vessel``
routes them to its other links (``sil_vessel.core.ROUTED_MESSAGES``), where a client nobody here
wrote receives them.

* MAVSDK (the native ``mavsdk`` binding): it has no AIS plugin (``Transponder`` is ADS-B only), so
  the messages are read through its ``MavlinkDirect`` plugin (the successor of
  MavlinkPassthrough), which decodes any message of the common dialect to JSON fields.
* MAVProxy (a child process on stdin) with its ``ais`` module loaded (it keeps the targets for its
  map but prints nothing): ``status AIS_VESSEL`` prints the last AIS_VESSEL its master link
  decoded.

Each test runs thesis scenario 02 (head-on: one obstacle) free at 2x with a third MAVLink port on
the vessel for the client; the client must report an AIS_VESSEL from the vessel's system id with a
synthetic MMSI (9xxxxxxxx: the SIL's tracks carry none) at a position in the basin, within a
bounded wall time. Nothing is judged on durations.
"""

from __future__ import annotations

import json
import math
import re
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned
from sil_vessel.harness.procs import free_port
from sil_vessel.harness.run import run_sil_scenario

from .test_sil_gcs_clients import MavProxy, wait_for

pytestmark = [pytest.mark.sil, pytest.mark.timeout(180)]

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "thesis" / "02_head_on.toml"
ORIGIN = GeodeticOrigin()  # the SIL's default [origin]
#: wall seconds the client has to see a target once it is started
WATCH_S = 60.0


def _in_basin(lat_deg: float, lon_deg: float) -> bool:
    n, e = geodetic_to_ned(ORIGIN, lat_deg, lon_deg)
    return math.hypot(n, e) < 100.0


def _run_with_client(tmp_path: Path, watch) -> dict[str, Any]:
    """Scenario 02 through sil-vessel + guidance-service with a third vessel link on a free port;
    ``watch(port)`` runs while both processes do and returns what the client saw. The daemon is
    stopped as soon as it returns, which ends the run."""
    port = free_port()
    seen: dict[str, Any] = {}

    def during(ctx: dict[str, Any]) -> None:
        bound = ctx["sil"].wait_for(rf"listening mavlink=udpin:127\.0\.0\.1:{port}\b", 5.0)
        assert bound is not None, ctx["sil"].text()[-2000:]
        try:
            seen.update(watch(port))
        finally:
            seen["daemon_log"] = ctx["daemon"].text()[-3000:]
            seen["sil_log"] = ctx["sil"].text()[-3000:]
            ctx["daemon"].stop()

    res = run_sil_scenario(
        SCENARIO,
        "sf",
        "position",
        speedup=2.0,
        out_dir=tmp_path,
        daemon_overrides={"timeouts.telemetry_s": 3.0},
        sil_config="[autopilot]\nsetpoint_timeout_s = 3.0\n[traffic]\nstagger = false\n",
        sil_extra_args=("--mavlink", f"udpin:127.0.0.1:{port}"),
        time_limit_s=WATCH_S + 60.0,
        during=during,
    )
    seen["run_error"] = res.error
    return seen


# --------------------------------------------------------------------------------- MAVSDK


def test_mavsdk_receives_the_daemons_ais_targets_through_the_sil(tmp_path):
    mavsdk = pytest.importorskip("mavsdk", minversion="4")
    from mavsdk.plugins.mavlink_direct import MavlinkDirect

    def watch(port: int) -> dict[str, Any]:
        gcs = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        sdk = mavsdk.Mavsdk(gcs)
        got: list[tuple[int, dict[str, Any]]] = []
        lock = threading.Lock()

        def on_ais(msg, _user) -> None:
            with lock:
                got.append((int(msg.system_id), json.loads(msg.fields_json)))

        try:
            assert sdk.add_any_connection(f"udpout://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
            system = sdk.first_autopilot(30.0)
            assert system is not None, "MAVSDK found no autopilot"
            direct = MavlinkDirect(system)
            direct.subscribe_message("AIS_VESSEL", on_ais)

            def one_in_basin():
                with lock:
                    return [f for _, f in got if _in_basin(f["lat"] * 1e-7, f["lon"] * 1e-7)]

            wait_for(one_in_basin, WATCH_S)
            with lock:
                return {"ais": list(got)}
        finally:
            sdk.destroy()

    seen = _run_with_client(tmp_path, watch)
    ais = seen.get("ais", [])
    context = f"{seen.get('run_error')}\n{seen.get('daemon_log')}\n{seen.get('sil_log')}"
    assert ais, "MAVSDK received no AIS_VESSEL\n" + context
    assert {sysid for sysid, _ in ais} == {1}  # re-sent under the vessel's system id
    mmsis = {int(f["MMSI"]) for _, f in ais}
    assert len(mmsis) == 1, mmsis  # the scenario's one obstacle
    assert all(900_000_000 <= m <= 999_999_999 for m in mmsis), mmsis  # synthetic MMSIs
    assert any(_in_basin(f["lat"] * 1e-7, f["lon"] * 1e-7) for _, f in ais), ais[-3:]


# ------------------------------------------------------------------------------- MAVProxy

#: one line of ``status AIS_VESSEL``: "AIS_VESSEL {MMSI : 912345678, lat : 599..., lon : 107..., ...}"
AIS_LINE = re.compile(r"AIS_VESSEL \{MMSI : (\d+), lat : (-?\d+), lon : (-?\d+)")


def test_mavproxy_receives_the_daemons_ais_targets_through_the_sil(tmp_path):
    pytest.importorskip("MAVProxy")

    def watch(port: int) -> dict[str, Any]:
        mp = MavProxy(port, tmp_path)
        try:
            mp.expect(r"online system 1", 60.0)
            mp.send("module load ais")
            mp.expect(r"Loaded module ais", 30.0)
            deadline = time.monotonic() + WATCH_S
            found: list[tuple[int, float, float]] = []

            def poll():
                mp.send("status AIS_VESSEL")
                try:
                    m = mp.expect(AIS_LINE.pattern, 2.0)
                except AssertionError:
                    return None
                found.append((int(m.group(1)), int(m.group(2)) * 1e-7, int(m.group(3)) * 1e-7))
                return _in_basin(found[-1][1], found[-1][2])

            wait_for(poll, max(1.0, deadline - time.monotonic()), period_s=0.5)
            return {"ais": found}
        finally:
            mp.close()
            (tmp_path / "mavproxy.out").write_text("\n".join(mp.lines))

    seen = _run_with_client(tmp_path, watch)
    ais = seen.get("ais", [])
    out = (tmp_path / "mavproxy.out").read_text() if (tmp_path / "mavproxy.out").exists() else ""
    context = f"{seen.get('run_error')}\n{out[-3000:]}\n{seen.get('daemon_log')}\n{seen.get('sil_log')}"
    assert ais, "MAVProxy printed no AIS_VESSEL\n" + context
    mmsis = {m for m, _, _ in ais}
    assert len(mmsis) == 1 and all(900_000_000 <= m <= 999_999_999 for m in mmsis), mmsis
    assert any(_in_basin(lat, lon) for _, lat, lon in ais), ais[-3:]
