"""The DNV Standard Ship Encounter Set mapped onto the CSE1 basin (``scenarios/standard/*.toml``).

Regenerate the 55 files (needs the optional ``scenarios`` extra, i.e. DNV's ``trafficgen``)::

    python -m guidance_service.sim.campaign.standard_set [--out scenarios/standard]

trafficgen generates each situation of ``scenarios/standard/source/baseline_situations_input``
(own ship at 10 kn on course 000, 1-3 targets with given relative bearing, speed ratio and vector
time, meeting at CPA 0); :func:`map_situation` maps its output (trafficgen's JSON, maritime units)
onto the basin with one length and one time scale (see ``docs/campaign.md``):

* length ``k_L = RING_M / RING_FULL_M`` = 9 m / 6 NM = 8.0994e-4 (the doc's example scaling);
* speed ``k_V = OWN_SPEED_MPS / (10 kn)`` = 0.25 / 5.1444 = 0.048596, every target at its own
  speed times ``k_V`` (speed ratios kept);
* time ``k_T = k_L / k_V`` = 1/60 (30 min of trafficgen's situation length -> 30 s);
* frame: full-scale NED at own ship's start (pymap3d ``geodetic2ned``), shifted so own ship starts
  at ``OWN_START_M`` (north -4.5 m), i.e. the basin origin is 3 NM north of own ship's start;
  own ship keeps course 000 to ``OWN_TARGET_M`` (north +8 m);
* keep-out radius ``r = k_L x 1000 m`` = 0.81 m: the scaled safe-passing distance r_min of check C1;
  where a target starts closer than that to own ship (situation 17: 758 m full scale) it is cut
  to ``START_CLEARANCE_FRACTION x`` the starting range, so that no run starts in collision.

Obstacle ids are ``ts<k>-<TYPE>`` with TYPE the situation abbreviation of the input file
(HO, CR-GW, CR-SO, OT-GW, OT-SO), ``k`` the encounter's position in the input.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pymap3d

KNOT_MPS = 1852.0 / 3600.0
RING_M = 9.0
RING_FULL_M = 6.0 * 1852.0
K_L = RING_M / RING_FULL_M
"""Length scale basin / full scale."""
OWN_SPEED_FULL_MPS = 10.0 * KNOT_MPS
OWN_SPEED_MPS = 0.25
K_V = OWN_SPEED_MPS / OWN_SPEED_FULL_MPS
"""Speed scale basin / full scale."""
K_T = K_L / K_V
"""Time scale basin / full scale (= 1/60)."""
OWN_START_M = (-4.5, 0.0)
OWN_TARGET_M = (8.0, 0.0)
R_MIN_FULL_M = 1000.0
RADIUS_M = round(K_L * R_MIN_FULL_M, 3)
START_CLEARANCE_FRACTION = 0.8
DURATION_S = 150.0
WORKSPACE = {"size_m": [20.0, 20.0], "cells": [100, 100]}
SEED = 2023
"""Seed of Python's ``random`` for trafficgen (its only random draw here is the target-ship
picture, identical for all three target ship files)."""

TYPE_ABBREV = {
    "head-on": "HO",
    "crossing-give-way": "CR-GW",
    "crossing-stand-on": "CR-SO",
    "overtaking-give-way": "OT-GW",
    "overtaking-stand-on": "OT-SO",
}
SOURCE_DIR = Path(__file__).resolve().parents[2] / "scenarios" / "standard" / "source"


def _ne(pos: Mapping[str, float], lat0: float, lon0: float) -> tuple[float, float]:
    n, e, _ = pymap3d.geodetic2ned(pos["lat"], pos["lon"], 0.0, lat0, lon0, 0.0)
    return float(n), float(e)


def situation_types(input_situation: Mapping[str, Any]) -> tuple[str, ...]:
    """The desired encounter types of a trafficgen input situation, in order."""
    return tuple(str(e["desiredEncounterType"]) for e in input_situation["encounters"])


def map_situation(number: int, input_situation: Mapping[str, Any], generated: Mapping[str, Any]) -> dict:
    """One scenario mapping (the TOML's content) from trafficgen's input and generated JSON."""
    types = situation_types(input_situation)
    own = generated["ownShip"]
    wp0 = own["waypoints"][0]["position"]
    lat0, lon0 = wp0["lat"], wp0["lon"]
    own_sog_kn = own["waypoints"][0]["leg"]["sog"]
    own_id = int(own["static"]["id"])
    obstacles = []
    lines = []
    for ts in generated["targetShips"]:
        k = int(ts["static"]["id"]) - own_id  # trafficgen: target id = own id + encounter number
        kind = types[k - 1]
        n, e = _ne(ts["waypoints"][0]["position"], lat0, lon0)
        sog_mps = ts["waypoints"][0]["leg"]["sog"] * KNOT_MPS
        cog = math.radians(ts["initial"]["heading"])
        range_m = math.hypot(n, e) * K_L
        radius = min(RADIUS_M, round(START_CLEARANCE_FRACTION * range_m, 3))
        obstacles.append(
            {
                "id": f"ts{k}-{TYPE_ABBREV[kind]}",
                "position_m": [round(OWN_START_M[0] + n * K_L, 3), round(OWN_START_M[1] + e * K_L, 3)],
                "velocity_mps": [
                    round(sog_mps * K_V * math.cos(cog), 4),
                    round(sog_mps * K_V * math.sin(cog), 4),
                ],
                "radius_m": radius,
            }
        )
        enc = input_situation["encounters"][k - 1]
        lines.append(
            f"ts{k}: {kind}, beta {enc.get('beta')} deg, speed ratio "
            f"{ts['waypoints'][0]['leg']['sog'] / own_sog_kn:.2f}, vector time {enc.get('vectorTime')} min, "
            f"starts {range_m / K_L:.0f} m from own ship"
        )
    title = str(generated.get("title", input_situation.get("title", "")))
    slug = "_".join(TYPE_ABBREV[t].lower().replace("-", "") for t in types)
    description = (
        f"DNV Standard Ship Encounter Set, situation {number:02d} ({title}): "
        f"{input_situation.get('description', '')}\n"
        + "\n".join(lines)
        + f"\nGenerated with trafficgen; mapped with k_L = {K_L:.5g} (6 NM -> 9 m), "
        f"k_V = {K_V:.5g} (10 kn -> {OWN_SPEED_MPS} m/s), k_T = k_L/k_V = {K_T:.5g}; own ship from "
        f"{list(OWN_START_M)} on course 000 to {list(OWN_TARGET_M)}; keep-out radius = k_L x 1000 m "
        f"(C1 r_min), at most {START_CLEARANCE_FRACTION} x the starting range."
    )
    return {
        "name": f"{number:02d}_{slug}",
        "description": description,
        "duration_s": DURATION_S,
        "workspace": dict(WORKSPACE),
        "own": {
            "start_m": list(OWN_START_M),
            "heading_deg": float(own["initial"].get("heading", 0.0)),
            "target_m": list(OWN_TARGET_M),
            "speed_mps": OWN_SPEED_MPS,
            "initial_speed_mps": OWN_SPEED_MPS,
        },
        "obstacles": obstacles,
    }


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int | float):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        if "\n" in v:
            return '"""' + v.replace("\\", "\\\\").replace('"""', '\\"""') + '"""'
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {v!r}")


def scenario_toml(data: Mapping[str, Any]) -> str:
    """The scenario mapping of :func:`map_situation` as TOML text (stable key order)."""
    out = [f"{k} = {_toml_value(data[k])}" for k in ("name", "description", "duration_s")]
    for table in ("workspace", "own"):
        out += ["", f"[{table}]"] + [f"{k} = {_toml_value(v)}" for k, v in data[table].items()]
    for o in data["obstacles"]:
        out += ["", "[[obstacles]]"] + [f"{k} = {_toml_value(v)}" for k, v in o.items()]
    return "\n".join(out) + "\n"


def input_files(source: Path = SOURCE_DIR) -> list[Path]:
    return sorted((source / "baseline_situations_input").glob("*.json"))


def map_all(inputs: Sequence[Mapping[str, Any]], generated: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """File name -> TOML text for every situation (inputs and outputs in the same order)."""
    files = {}
    for i, (inp, gen) in enumerate(zip(inputs, generated, strict=True), start=1):
        data = map_situation(i, inp, gen)
        files[f"{data['name']}.toml"] = scenario_toml(data)
    return files


def generate(source: Path = SOURCE_DIR) -> list[dict]:
    """Run trafficgen on the input files; its output as the JSON it writes (needs ``trafficgen``)."""
    from trafficgen.ship_traffic_generator import generate_traffic_situations
    from trafficgen.write_traffic_situation_to_file import write_traffic_situations_to_json_file

    settings = Path(__import__("trafficgen").__file__).parent / "settings" / "encounter_settings.json"
    random.seed(SEED)
    situations = generate_traffic_situations(
        source / "baseline_situations_input",
        source / "own_ship" / "own_ship.json",
        source / "target_ships",
        settings,
    )
    with tempfile.TemporaryDirectory() as tmp:
        write_traffic_situations_to_json_file(situations, Path(tmp))
        return [json.loads(f.read_text(encoding="utf-8")) for f in sorted(Path(tmp).glob("*.json"))]


def regenerate(source: Path = SOURCE_DIR) -> dict[str, str]:
    """File name -> TOML text, generated with trafficgen from the input files."""
    inputs = [json.loads(f.read_text(encoding="utf-8")) for f in input_files(source)]
    return map_all(inputs, generate(source))


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m guidance_service.sim.campaign.standard_set")
    p.add_argument(
        "--out", default=str(SOURCE_DIR.parent), help="output directory (default scenarios/standard)"
    )
    args = p.parse_args(argv)
    try:
        files = regenerate()
    except ImportError:
        print("error: trafficgen is not installed (pip install 'seaguide[scenarios]')", file=sys.stderr)
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (out / name).write_text(text, encoding="utf-8")
    print(f"wrote {len(files)} scenarios to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
