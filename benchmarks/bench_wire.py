"""Wire codec and simulated traffic: per-track encode/decode and the per-step traffic poll.

No issue target; the budget is the ``sil-vessel --speedup max`` target (>= 100x real time at a
100 Hz plant step, i.e. <= 100 us of wall time per simulated step in total), so the traffic poll
of one plant step with nothing due should cost ~1 us and a report ~tens of us.
"""

from __future__ import annotations

from benchmarks.harness import Case
from guidance_service.geodesy import GeodeticOrigin
from guidance_service.sim.scenario import ObstacleSpec
from guidance_service.wire.codec import (
    decode_track,
    encode_track,
    encode_track_json,
    obstacle_from_track,
    track_from_obstacle,
)
from guidance_service.world import Obstacle
from sil_vessel.traffic import TrafficModel

ORIGIN = GeodeticOrigin()
SPECS = tuple(ObstacleSpec(f"ts{i}", (float(i), -float(i)), (0.1, 0.05 * i), 1.5) for i in range(5))


def cases() -> list[Case]:
    ob = Obstacle("ts1", -2.0, 0.3, 0.1, 0.0, 1.5)
    track = track_from_obstacle(ob, timestamp_s=1.0, origin=ORIGIN, heading_rad=0.0, yaw_rate_rps=0.0)
    pb = encode_track(track)
    js = encode_track_json(track)

    quiet = TrafficModel(SPECS, report_interval_s=1.0)
    quiet.due(0.0)
    state = {"t": 0.0}

    def poll_nothing_due() -> object:
        return quiet.due(0.5)  # same time again: nothing due

    def poll_100hz() -> object:  # 5 tracks at 1 s: one plant step at 100 Hz, reports included
        state["t"] += 0.01
        return busy.due(state["t"], ORIGIN)

    busy = TrafficModel(SPECS, report_interval_s=1.0, position_noise_m=0.1, drop_probability=0.1, seed=1)

    return [
        Case("encode_track (protobuf)", lambda: encode_track(track), number=5000),
        Case("decode_track (protobuf)", lambda: decode_track(pb, "application/protobuf"), number=5000),
        Case("encode_track_json", lambda: encode_track_json(track), number=2000),
        Case("decode_track (json)", lambda: decode_track(js, "application/json"), number=2000),
        Case("track_from_obstacle + lat/lon", lambda: track_from_obstacle(ob, timestamp_s=1, origin=ORIGIN)),
        Case("obstacle_from_track (NED)", lambda: obstacle_from_track(track), number=5000),
        Case("obstacle_from_track (geodetic)", lambda: obstacle_from_track(track, origin=ORIGIN)),
        Case("traffic poll, nothing due", poll_nothing_due, number=5000),
        Case("traffic poll per 100 Hz step (5 tracks, noise)", poll_100hz, number=2000),
    ]
