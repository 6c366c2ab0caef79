"""sil-vessel throughput: simulated seconds per wall second at ``--speedup max``.

Target (issue 4): with one MAVLink client and telemetry at the default rates, >= 100x real
time, i.e. <= 10,000 us of wall time per simulated second (the ``per sim s`` cases below).

* ``core step ...``: :meth:`SilCore.step` alone (plant + control + telemetry building), per step.
* ``loop max speed ...``: the real I/O loop (:func:`sil_vessel.main.run_loop`) in-process on a
  real ``udpin`` endpoint with one client on loopback (a thread draining its socket), 10 s of
  simulated time per call, reported per simulated second. ``idle`` is disarmed; ``guided`` is
  armed in GUIDED driving to a setpoint 22 m away (controller + QP allocator every 2nd step).

``python -m benchmarks.bench_sil --realtime SECONDS`` instead runs the loop at speedup 1 for that
long (with the same client) and prints the worst lag behind the step deadlines (target: never
more than one 10 ms step over 10 minutes).
"""

from __future__ import annotations

import atexit
import socket
import sys
import threading

from benchmarks.harness import Case
from guidance_service.mavlink.dialect import mavlink
from guidance_service.mavlink.endpoint import open_endpoints
from sil_vessel.clock import Pacer
from sil_vessel.config import config_from_mapping
from sil_vessel.core import SilCore
from sil_vessel.main import run_loop

SIM_S_PER_CALL = 10.0
POS_YAW = 0b1001_1111_1000


class _Client:
    """A loopback MAVLink peer: registers with one HEARTBEAT, then drains what the vessel sends."""

    def __init__(self, vessel_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.mav = mavlink.MAVLink(None, 255, 190)
        self.addr = ("127.0.0.1", vessel_port)
        self.received = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.addr)

    def _drain(self) -> None:
        while not self._stop.is_set():
            try:
                self.sock.recv(65535)
                self.received += 1
            except TimeoutError:
                continue
            except OSError:
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        self.sock.close()


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _setup(guided: bool, speedup: str = "max"):
    port = _free_port()
    data = {"sim": {"speedup": speedup}, "mavlink": {"endpoints": [f"udpin:127.0.0.1:{port}"]}}
    if guided:
        data["autopilot"] = {"setpoint_timeout_s": 600.0, "initial_mode": "GUIDED"}
    cfg = config_from_mapping(data)
    eps = open_endpoints(cfg.mavlink.endpoints, 1, 1, None, (), cfg.mavlink.udp_receive_buffer_bytes)
    core = SilCore(cfg, n_links=1)
    client = _Client(port)
    client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    if guided:
        client.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        client.send(
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 1, POS_YAW, 20.0, 10.0, 0, 0, 0, 0, 0, 0, 0, 1.0, 0
            )
        )

    def close() -> None:
        client.close()
        for ep in eps:
            ep.close()

    atexit.register(close)
    pacer = Pacer(core.dt_s, cfg.sim.speedup_factor)
    steps = round(SIM_S_PER_CALL * cfg.sim.plant_rate_hz)

    def call() -> None:
        run_loop(core, eps, pacer, None, core.step_index + steps)

    call()  # the client registers during the first call
    if guided:
        assert core.ap.armed and core.ap.target is not None, "guided benchmark did not arm"
    return call, core, client


def _core_step_case(guided: bool) -> Case:
    cfg = config_from_mapping(
        {"autopilot": {"setpoint_timeout_s": 600.0, "initial_mode": "GUIDED"}} if guided else {}
    )
    core = SilCore(cfg)
    if guided:
        gcs = mavlink.MAVLink(None, 255, 190)
        parser = mavlink.MAVLink(None, 1, 1)
        for msg in (
            mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0),
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, 1, POS_YAW, 20.0, 10.0, 0, 0, 0, 0, 0, 0, 0, 1.0, 0
            ),
        ):
            core.handle(0, parser.parse_buffer(msg.pack(gcs))[0])

    def run_100() -> None:
        for _ in range(100):
            core.step()

    name = "guided" if guided else "idle"
    return Case(
        f"core step ({name}, default telemetry)",
        run_100,
        number=5,
        repeat=15,
        unit_scale=100,
        note="per step",
    )


def cases() -> list[Case]:
    idle_call, _, _ = _setup(guided=False)
    guided_call, _, _ = _setup(guided=True)
    return [
        _core_step_case(False),
        _core_step_case(True),
        Case(
            "loop max speed, idle, 1 udp client, per sim s",
            idle_call,
            number=1,
            repeat=7,
            target_us=10_000.0,
            unit_scale=SIM_S_PER_CALL,
        ),
        Case(
            "loop max speed, guided, 1 udp client, per sim s",
            guided_call,
            number=1,
            repeat=7,
            target_us=10_000.0,
            unit_scale=SIM_S_PER_CALL,
        ),
    ]


def bare_sleep_loop_lag_s(seconds: float, dt_s: float = 0.01) -> float:
    """Worst lag of a bare ``dt_s`` loop that only sleeps to absolute deadlines (the host's floor)."""
    import time

    t0 = time.monotonic()
    worst = 0.0
    for k in range(1, round(seconds / dt_s) + 1):
        worst = max(worst, time.monotonic() - (t0 + (k - 1) * dt_s))
        r = t0 + k * dt_s - time.monotonic()
        if r > 0:
            time.sleep(r)
    return worst


def realtime(seconds: float) -> int:
    """Run at speedup 1 for ``seconds`` (armed, GUIDED) and print the pacing statistics."""
    port = _free_port()
    cfg = config_from_mapping(
        {
            "mavlink": {"endpoints": [f"udpin:127.0.0.1:{port}"]},
            "autopilot": {"setpoint_timeout_s": 600.0, "initial_mode": "GUIDED"},
        }
    )
    eps = open_endpoints(cfg.mavlink.endpoints, 1, 1, None, (), cfg.mavlink.udp_receive_buffer_bytes)
    core = SilCore(cfg, n_links=1)
    client = _Client(port)
    client.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3))
    client.send(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    client.send(
        mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, POS_YAW, 20.0, 10.0, 0, 0, 0, 0, 0, 0, 0, 1.0, 0
        )
    )
    pacer = Pacer(core.dt_s, 1.0)
    stats = run_loop(core, eps, pacer, None, round(seconds * cfg.sim.plant_rate_hz))
    client.close()
    for ep in eps:
        ep.close()
    print(
        f"speedup 1 for {stats.sim_time_s:.1f} s sim / {stats.wall_time_s:.1f} s wall: "
        f"max lag {stats.max_lag_steps:.2f} steps ({stats.max_lag_s * 1e3:.2f} ms), "
        f"{stats.late_steps} steps started > 1 step late, client received {client.received} messages"
    )
    span = min(seconds, 30.0)
    base = bare_sleep_loop_lag_s(span)
    print(f"host floor: a bare 100 Hz sleep loop (no work) lagged up to {base * 1e3:.2f} ms over {span:g} s")
    return 0 if stats.max_lag_steps <= 1.0 else 1


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--realtime":
        raise SystemExit(realtime(float(sys.argv[2])))
    print("usage: python -m benchmarks.bench_sil --realtime SECONDS   (or: python -m benchmarks sil)")
    raise SystemExit(2)
