"""guidance-dashboard: per-event work in-process, and the whole process under load.

Targets (issue 6): page updates >= 10 Hz per vessel with 100 tracks shown; the dashboard process
uses <= 10 % of one core at that load.

``cases()`` (``python -m benchmarks dashboard``): the in-process costs the process pays per
message and per tick - decoding one track / one state into the view model, and one tick (build
the view of 1 vessel + 100 tracks and serialise it once, whatever the number of clients). At
10 Hz a tick of 10,000 us would be 10 % of a core by itself; the target shown is a fifth of that.

``python -m benchmarks.bench_dashboard [--seconds 10] [--tracks 100]``: the process benchmark.
Starts ``guidance-dashboard`` in a subprocess (HTTP and Zenoh on free loopback ports), feeds it
from this process with ``--tracks`` synthetic tracks at 1 Hz each (staggered) and one vessel's
telemetry at 10 Hz (state, plan, encounters with 10 entries, health: 40 messages/s), connects one
Server-Sent-Events client, and measures over ``--seconds`` (after a 3 s warm-up), in 1 s
windows: the dashboard's CPU time (utime + stime from ``/proc/<pid>/stat``) as % of one core,
and the tick events per second the client receives. Prints the medians (and the worst window).
"""

from __future__ import annotations

import argparse
import http.client
import math
import os
import re
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

from benchmarks.harness import Case
from guidance_service.dashboard.sse import dumps, sse_event
from guidance_service.dashboard.view_model import DashboardModel
from guidance_service.encounters.types import Encounter, Role, Side, Situation
from guidance_service.guidance.stepwise import GuidanceState
from guidance_service.models.cse1 import VesselState
from guidance_service.paths.params import PathParams
from guidance_service.paths.path import Path as BezierPath
from guidance_service.wire import telemetry as tm
from guidance_service.wire.codec import encode_message, encode_track, track_from_obstacle
from guidance_service.wire.track_pb2 import TimeBase
from guidance_service.world import Obstacle

N_TRACKS = 100
PROTO = "application/protobuf"


def _track(i: int, t: float) -> tuple[str, bytes]:
    a = 2.0 * math.pi * i / N_TRACKS
    r = 20.0 + (i % 7) * 5.0
    ob = Obstacle(
        f"t{i:03d}", r * math.cos(a), r * math.sin(a), 0.5 * math.cos(a + 2.0), 0.5 * math.sin(a + 2.0), 1.5
    )
    msg = track_from_obstacle(ob, timestamp_s=t, source="bench", time_base=TimeBase.TIME_BASE_SIMULATION)
    return f"seaguide/tracks/bench/{ob.id}", encode_track(msg)


def _guidance() -> GuidanceState:
    wps = ((0.0, 0.0), (10.0, 2.0), (20.0, 0.0), (30.0, 5.0))
    path, _ = BezierPath.from_waypoints(wps, PathParams(method="pragmatic"))
    return GuidanceState(target=(40.0, 0.0), waypoints=wps, path=path)


def _encounters(vessel_id: str, t: float, n: int = 10) -> object:
    encs = [
        Encounter(
            f"bench/t{i:03d}",
            Situation.CROSSING,
            Role.GIVE_WAY,
            "Rule 15",
            Side.STARBOARD,
            30.0 - i,
            0.5,
            -0.5,
            1.5,
            2.0 + i,
            20.0 + i,
            i % 2 == 0,
        )
        for i in range(n)
    ]
    return tm.encounters_message(vessel_id, t, encs)


def _telemetry(vessel_id: str, k: int, guidance: GuidanceState) -> list[tuple[str, object]]:
    t = 0.1 * k
    state = VesselState(0.3 * t, 2.0 * math.sin(0.05 * t), 0.1, 0.3, 0.0, 0.0)
    pre = f"seaguide/vessels/{vessel_id}"
    return [
        (f"{pre}/state", tm.state_message(vessel_id, t, state, guidance_mode="following", armed=True)),
        (f"{pre}/plan", tm.plan_message(vessel_id, t, guidance, planner="sf", sigma=1.5)),
        (f"{pre}/encounters", _encounters(vessel_id, t)),
        (f"{pre}/health", tm.health_message(vessel_id, t, links={"mavlink": tm.LinkStatus(True, 0.05, k)})),
    ]


# --------------------------------------------------------------------------- in-process cases


def cases() -> list[Case]:
    model = DashboardModel()
    guidance = _guidance()
    for i in range(N_TRACKS):
        key, payload = _track(i, 0.0)
        model.ingest(key, payload, PROTO, 0.0)
    for key, msg in _telemetry("cse1", 0, guidance):
        model.ingest(key, encode_message(msg), PROTO, 0.0)
    track_key, track_payload = _track(7, 1.0)
    state_key, state_msg = _telemetry("cse1", 5, guidance)[0]
    state_payload = encode_message(state_msg)
    clock = [1.0]

    def ingest_track() -> None:
        model.ingest(track_key, track_payload, PROTO, 1.0)

    def ingest_state() -> None:
        model.ingest(state_key, state_payload, PROTO, 1.0)

    def tick() -> None:
        clock[0] += 0.1
        sse_event("tick", dumps(model.tick(clock[0])))

    many = DashboardModel()
    for i in range(N_TRACKS):
        key, payload = _track(i, 0.0)
        many.ingest(key, payload, PROTO, 0.0)
    for v in range(5):
        for key, msg in _telemetry(f"v{v}", 0, guidance):
            many.ingest(key, encode_message(msg), PROTO, 0.0)

    def tick_5() -> None:
        clock[0] += 0.1
        sse_event("tick", dumps(many.tick(clock[0])))

    return [
        Case("ingest one track (decode + view fields)", ingest_track, number=2000, target_us=100.0),
        Case("ingest one state", ingest_state, number=2000, target_us=100.0),
        Case("tick + serialise, 1 vessel + 100 tracks", tick, number=100, target_us=2000.0),
        Case("tick + serialise, 5 vessels + 100 tracks", tick_5, number=50, target_us=4000.0),
    ]


# --------------------------------------------------------------------------- process benchmark


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cpu_s(pid: int) -> float:
    """utime + stime of a process, seconds (``/proc/<pid>/stat`` fields 14 and 15)."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text.rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class _Feeder(threading.Thread):
    def __init__(self, endpoint: str, n_tracks: int) -> None:
        super().__init__(daemon=True)
        import zenoh

        from guidance_service.bus.session import open_session

        self.session = open_session("peer", [], [endpoint])
        self.n_tracks = n_tracks
        self.halt = threading.Event()
        self.enc = zenoh.Encoding.APPLICATION_PROTOBUF
        self.sent = 0

    def run(self) -> None:
        guidance = _guidance()
        t0 = time.monotonic()
        k = 0
        while not self.halt.is_set():
            for key, msg in _telemetry("cse1", k, guidance):
                self.session.put(key, encode_message(msg), encoding=self.enc)
                self.sent += 1
            # 1 Hz per track, staggered: a tenth of them every 0.1 s
            for i in range(k % 10, self.n_tracks, 10):
                key, payload = _track(i, 0.1 * k)
                self.session.put(key, payload, encoding=self.enc)
                self.sent += 1
            k += 1
            self.halt.wait(max(0.0, t0 + 0.1 * k - time.monotonic()))

    def stop(self) -> None:
        self.halt.set()
        self.join(5.0)
        self.session.close()


class _SseClient(threading.Thread):
    def __init__(self, port: int) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.ticks: list[float] = []
        self.bytes = 0
        self.tracks_seen = 0
        self.halt = threading.Event()

    def run(self) -> None:
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=5)
        conn.request("GET", "/events")
        resp = conn.getresponse()
        event = ""
        while not self.halt.is_set():
            line = resp.fp.readline()
            if not line:
                return
            self.bytes += len(line)
            if line.startswith(b"event: "):
                event = line[7:].strip().decode()
            elif line.startswith(b"data: ") and event == "tick":
                self.ticks.append(time.monotonic())
                self.tracks_seen = line.count(b'"key":')


def run_process_benchmark(seconds: float = 10.0, n_tracks: int = N_TRACKS) -> dict[str, float]:
    """Run the process benchmark (module docstring); returns the medians and extremes."""
    zport = _free_port()
    endpoint = f"tcp/127.0.0.1:{zport}"
    argv = [sys.executable, "-m", "guidance_service.dashboard.server", "--http", "127.0.0.1:0",
            "--zenoh-listen", endpoint]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    feeder = client = None
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        if m is None:
            raise RuntimeError(f"dashboard did not start: {line}{proc.stdout.read()}")
        feeder = _Feeder(endpoint, n_tracks)
        feeder.start()
        client = _SseClient(int(m.group(1)))
        client.start()
        time.sleep(3.0)  # warm-up: every track reported at least twice
        cpu_pct: list[float] = []
        rates: list[float] = []
        c0, w0, n0 = _cpu_s(proc.pid), time.monotonic(), len(client.ticks)
        cs, ws = c0, w0
        for _ in range(max(1, round(seconds))):
            time.sleep(1.0)
            c1, w1, n1 = _cpu_s(proc.pid), time.monotonic(), len(client.ticks)
            cpu_pct.append(100.0 * (c1 - c0) / (w1 - w0))
            rates.append((n1 - n0) / (w1 - w0))
            c0, w0, n0 = c1, w1, n1
        total_pct = 100.0 * (c0 - cs) / (w0 - ws)
        return {
            "cpu_pct_median": statistics.median(cpu_pct),
            "cpu_pct_max": max(cpu_pct),
            "cpu_pct_total": total_pct,
            "events_hz_median": statistics.median(rates),
            "events_hz_min": min(rates),
            "tracks_shown": float(client.tracks_seen),
            "bytes_per_event": client.bytes / max(1, len(client.ticks)),
            "messages_per_s_in": feeder.sent / (time.monotonic() - ws + 3.0),
        }
    finally:
        if client is not None:
            client.halt.set()
        if feeder is not None:
            feeder.stop()
        proc.terminate()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_dashboard", description=__doc__.split("\n")[0]
    )
    p.add_argument("--seconds", type=float, default=10.0, help="measurement time (default 10 s)")
    p.add_argument("--tracks", type=int, default=N_TRACKS, help="synthetic tracks at 1 Hz (default 100)")
    args = p.parse_args(argv)
    r = run_process_benchmark(args.seconds, args.tracks)
    ok_cpu = "ok" if r["cpu_pct_median"] <= 10.0 else "MISS"
    ok_rate = "ok" if r["events_hz_median"] >= 10.0 * 0.98 else "MISS"
    head = f"guidance-dashboard, {args.tracks} tracks at 1 Hz + 1 vessel at 10 Hz"
    print(f"{head}, {args.seconds:g} s in 1 s windows")
    print(f"  tracks shown on the page          {r['tracks_shown']:.0f}")
    print(f"  messages in (Zenoh)               {r['messages_per_s_in']:.0f} /s")
    cpu = (
        f"median {r['cpu_pct_median']:.1f} % of a core (max window {r['cpu_pct_max']:.1f} %, "
        f"whole run {r['cpu_pct_total']:.1f} %)"
    )
    print(f"  CPU of the dashboard process      {cpu}   target <= 10 %  {ok_cpu}")
    rate = f"median {r['events_hz_median']:.2f} Hz per vessel (min window {r['events_hz_min']:.2f} Hz)"
    print(f"  page updates (SSE tick events)    {rate}   target >= 10 Hz  {ok_rate}")
    print(f"  event size                        {r['bytes_per_event'] / 1000:.1f} kB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
