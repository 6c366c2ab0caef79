"""The SIL vessel's simulation core: autopilot + controller + allocator + plant + telemetry.

No sockets, no clocks, no randomness: :class:`SilCore` advances in fixed plant steps
(``1 / plant_rate_hz``, 100 Hz by default) whatever the speedup, and every message it emits
carries the simulated time. The I/O loop (:mod:`sil_vessel.main`) feeds it decoded messages
with :meth:`SilCore.handle` (they take effect at the current step) and calls
:meth:`SilCore.step`; the same scenario and the same message sequence at the same steps give
the same trajectory.

Per step ``k`` (time ``t_k = k / plant_rate_hz``): the failsafe is checked; every
``plant_rate_hz / control_rate_hz`` steps the commanded ``tau`` is recomputed (zero when
disarmed; MANUAL: MANUAL_CONTROL x/y/r times the maximum generalised forces of
:func:`~guidance_service.allocation.max_generalised_forces` (CSE1: X 2.06 N, Y 4.49 N,
N 1.74 N m, each reachable in both directions with the other two zero); HOLD/GUIDED:
:class:`~sil_vessel.station_keeping.StationKeeper`) and allocated by the QP allocator, whose
achieved ``tau`` is held over the next steps; one RK4 step of the CSE1 model (4.2) (in a current
or wind, ``[environment]`` or the scenario's, the relative-velocity model of
:mod:`guidance_service.models.environment`; with ``[sim] plant_mismatch`` or the scenario's
``[plant]``, a perturbed plant while the station keeper keeps the design model); then the
telemetry due at ``t_{k+1}`` is emitted.

PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET are served from the parameter table of
:mod:`sil_vessel.parameters`; an accepted PARAM_SET rewrites the config it mirrors and the
autopilot limits, failsafe deadline and station keeper are rebuilt at once (the next step uses
them).

AUTO follows the uploaded mission (items 1..n, in order from the current one) and RTL drives to
home (the start position), both with the station keeper (:func:`~sil_vessel.station_keeping.
reference_toward`); an item within ``waypoint_radius_m`` is reached (MISSION_ITEM_REACHED to
every link, "Reached waypoint #n"), and after the last one the vessel switches to HOLD
("Mission Complete"), as ArduPilot Rover with ``MIS_DONE_BEHAVE = 0``. ``MAV_CMD_MISSION_START``
(param1: first item, 0 = the current one) enters AUTO; without a mission it is FAILED.

Commands the core serves itself (not the autopilot): SET_MESSAGE_INTERVAL (param2 -1, 0 or up to
``MAX_INTERVAL_US``, else DENIED), GET_MESSAGE_INTERVAL, REQUEST_MESSAGE (every stream and
AUTOPILOT_VERSION), REQUEST_AUTOPILOT_CAPABILITIES, GET_HOME_POSITION, DO_SET_MISSION_CURRENT
and MISSION_START. Every parameter a command uses must be finite and in its range (else DENIED
and counted malformed).

The battery (:class:`~sil_vessel.config.BatteryConfig`) is integrated every plant step from the
thrust the allocator achieved.

No message stops the core: an exception inside :meth:`SilCore.handle` (a defect) is logged,
counted in ``internal_errors`` and the message dropped; the fuzz tier asserts it stays 0.

Outputs are ``(link, message)`` pairs: ``link >= 0`` that link, ``None`` every link, and a
negative ``link`` every link except ``-1 - link`` (used to relay MISSION_ITEM_REACHED).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from typing import Any

from guidance_service.allocation import QpAllocator, build_configuration, max_generalised_forces
from guidance_service.allocation.result import AllocationResult
from guidance_service.frames import wrap_pi
from guidance_service.geodesy import GeodeticOrigin, geodetic_to_ned
from guidance_service.models.cse1 import Cse1Model, VesselState
from guidance_service.models.environment import EnvironmentProcess
from guidance_service.models.integrators import rk4_step, rk4_step_env
from guidance_service.models.mismatch import Mismatch, perturb
from guidance_service.params import ThrusterLayout
from guidance_service.sim.scenario import Scenario
from sil_vessel import autopilot as ap
from sil_vessel import parameters as pm
from sil_vessel import telemetry as tm
from sil_vessel.autopilot import AutopilotParams, Mode
from sil_vessel.config import SilConfig
from sil_vessel.mission import MAV_CMD_DO_SET_MISSION_CURRENT, MissionItem, MissionServer
from sil_vessel.station_keeping import (
    StationKeeper,
    Underactuated,
    reference_from_hold,
    reference_from_target,
    reference_toward,
)

log = logging.getLogger(__name__)

Out = list[tuple[int | None, Any]]

MAV_CMD_GET_MESSAGE_INTERVAL = 510
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
MAV_CMD_GET_HOME_POSITION = 410
MAV_CMD_MISSION_START = 300
MSG_ID_AUTOPILOT_VERSION = 148
#: message ids are 24-bit in MAVLink 2
MAX_MESSAGE_ID = 2**24 - 1

#: messages that are normal traffic from a GCS/companion and need no action (not counted)
IGNORED_MESSAGES = frozenset({"HEARTBEAT", "RADIO_STATUS", "SYSTEM_TIME", "TIMESYNC"})
#: messages the vessel forwards from the link they arrived on to every other link with a peer,
#: re-sent under its own system id (the daemon's AIS targets reach the ground stations, as
#: ArduPilot's AP_AIS reports its receiver's vessels)
ROUTED_MESSAGES = frozenset({"AIS_VESSEL"})


class SilCore:
    """One simulated vessel (see the module docstring)."""

    def __init__(
        self,
        cfg: SilConfig,
        scenario: Scenario | None = None,
        n_links: int = 1,
        model: Cse1Model | None = None,
        layout: ThrusterLayout | None = None,
    ) -> None:
        self.cfg = cfg
        # the vessel: the scenario's [vessel] profile, else the config's (model/layout override it)
        vessel = scenario.vessel if scenario is not None and scenario.vessel is not None else cfg.vessel
        self.profile = vessel.load()
        model = model if model is not None else Cse1Model(self.profile.model)
        layout = layout if layout is not None else self.profile.thrusters
        sim = cfg.sim
        self.rate_hz = sim.plant_rate_hz
        self.dt_s = 1.0 / sim.plant_rate_hz
        self.control_every = sim.plant_rate_hz // sim.control_rate_hz
        self.model = model
        self.layout = layout
        self.allocator = QpAllocator(layout)
        self.thrusters = build_configuration(layout)
        self.tau_max = max_generalised_forces(layout)
        env = scenario.environment if scenario is not None and scenario.environment is not None else None
        env = env if env is not None else cfg.environment
        self.environment = EnvironmentProcess(env, self.dt_s) if not env.calm else None
        if sim.plant_mismatch > 0.0:
            fraction, seed = sim.plant_mismatch, sim.seed
        elif scenario is not None:
            fraction, seed = scenario.plant.mismatch, scenario.plant.seed
        else:
            fraction, seed = 0.0, 0
        self.mismatch: Mismatch | None = perturb(model.params, fraction, seed) if fraction > 0.0 else None
        self.plant = Cse1Model(self.mismatch.params) if self.mismatch is not None else model
        if self.mismatch is not None:
            log.info("plant mismatch %s", self.mismatch.summary())
        if self.environment is not None:
            log.info("environment %s", env)
        integral = cfg.station_keeping.integral
        self.integral = integral == "on" or (
            integral == "auto" and (self.environment is not None or self.mismatch is not None)
        )
        self.xi: tuple[float, float] = (0.0, 0.0)
        self.keeper = self._keeper(cfg)
        if scenario is not None:
            n0, e0 = scenario.own.start_m
            h0 = scenario.own.heading_rad
        else:
            n0, e0, h0 = sim.start_north_m, sim.start_east_m, math.radians(sim.start_heading_deg)
        self.state = VesselState(float(n0), float(e0), wrap_pi(h0), 0.0, 0.0, 0.0)
        self.step_index = 0
        self.ap_params = autopilot_params(cfg)
        self.params = pm.table_from_config(cfg, self.tau_max)
        self.ap = ap.initial_state(ap.MODE_BY_NAME[cfg.autopilot.initial_mode], self.state)
        o = cfg.origin
        self.origin = tm.Geodetic(o.latitude_deg, o.longitude_deg, o.altitude_m)
        self.home_ned = (self.state.north_m, self.state.east_m)
        self.home = tm.ned_to_geodetic(self.home_ned[0], self.home_ned[1], self.origin)
        self.mission = MissionServer((self.home.latitude_deg, self.home.longitude_deg, self.home.altitude_m))
        defaults = tm.default_intervals(cfg.telemetry, self.rate_hz)
        self.schedules = [tm.StreamSchedule(defaults, self.rate_hz) for _ in range(n_links)]
        self.zero_allocation = self.allocator.allocate((0.0, 0.0, 0.0))
        # warm up: the first saturated allocation imports/initialises the QP solver (~50 ms)
        self.allocator.allocate(tuple(10.0 * t for t in self.tau_max))  # type: ignore[arg-type]
        self.allocation: AllocationResult = self.zero_allocation
        self.tau: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.malformed = 0
        self.unsupported = 0
        self.routed = 0
        self.not_for_us = 0
        self.link_signature = 0
        self.link_bad_data = 0
        self.link_unknown = 0
        self.internal_errors = 0
        self.battery_used_wh = 0.0
        self.battery_power_w = cfg.battery.idle_power_w
        self._geo_state: VesselState | None = None
        self._geo = self.home

    def _keeper(self, cfg: SilConfig) -> StationKeeper:
        """The DP controller, or the steering of an underactuated profile (station_keeping)."""
        p = self.profile
        ua = None if p.fully_actuated else Underactuated(cfg.steering, p.max_speed_mps, p.max_yaw_rate_rps)
        return StationKeeper(cfg.station_keeping, self.model, self.tau_max, ua, self.integral)

    # ---- time ---------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        """Simulated time of the current step, ``step_index / plant_rate_hz``."""
        return self.step_index / self.rate_hz

    @property
    def time_boot_ms(self) -> int:
        return self.step_index * 1000 // self.rate_hz

    @property
    def time_usec(self) -> int:
        return self.step_index * 1_000_000 // self.rate_hz

    # ---- counters -----------------------------------------------------------------------
    def note_link_rejections(self, signature: int, bad_data: int, unknown: int) -> None:
        """Totals of the frames the endpoints rejected before decoding (for the counters)."""
        self.link_signature = signature
        self.link_bad_data = bad_data
        self.link_unknown = unknown

    def counts(self) -> dict[str, int]:
        """The rejection counters (see :mod:`sil_vessel.telemetry`)."""
        c = self.ap.counters
        pc = self.params.counters
        return {
            "REJ_MALF": c.malformed + self.mission.rejected + self.malformed + pc.rejected,
            "REJ_SIGN": self.link_signature,
            "REJ_JUNK": self.link_bad_data,
            "REJ_UNSUP": self.link_unknown + self.unsupported + pc.unknown,
            "REJ_MODE": c.wrong_mode,
            "IGN_TARGET": c.not_for_us + self.not_for_us + pc.not_for_us,
        }

    # ---- input --------------------------------------------------------------------------
    def _for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.ap_params.system_id) and tc in (0, self.ap_params.component_id)

    def handle(self, link: int, msg: Any, wall_s: float = 0.0) -> Out:
        """Apply one decoded message received on ``link``; returns what to send.

        ``wall_s`` is only used for mission-transfer retries (see :mod:`sil_vessel.mission`).
        Never raises: see the module docstring.
        """
        try:
            return self._handle(link, msg, wall_s)
        except Exception:
            self.internal_errors += 1
            if self.internal_errors <= 10:
                log.exception("message %s dropped by an internal error", _type_of(msg))
            return []

    @property
    def auto_available(self) -> bool:
        """Whether AUTO can be entered: a mission with at least one waypoint."""
        return self.mission.count > 1

    def _handle(self, link: int, msg: Any, wall_s: float) -> Out:
        t = msg.get_type()
        if t in ap.AUTOPILOT_MESSAGES:
            tr = ap.handle(self.ap_params, self.ap, msg, self.sim_time_s, self.state, self.auto_available)
            if tr.handled:
                self.ap = tr.state
                out: Out = [
                    (link, _ack(a.command, a.result, a.target_system, a.target_component)) for a in tr.acks
                ]
                out.extend((None, tm.statustext(x.severity, x.text)) for x in tr.texts)
                return out
            return self._command(link, msg, wall_s)
        if t in MissionServer.MESSAGES:
            if not self._for_us(msg):
                self.not_for_us += 1
                return []
            return self.mission.handle(link, msg, wall_s)
        if t in pm.PARAM_MESSAGES:
            return self._parameter(link, msg)
        if t == "REQUEST_DATA_STREAM":
            return self._request_data_stream(link, msg)
        if t in IGNORED_MESSAGES:
            return []
        if t in ROUTED_MESSAGES:
            self.routed += 1
            return [(-1 - link, msg)]
        self.unsupported += 1
        return []

    def _command(self, link: int, msg: Any, wall_s: float) -> Out:
        cmd = msg.command
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if not self._for_us(msg):
            self.not_for_us += 1
            return []
        params = (msg.param1, msg.param2, msg.param3, msg.param4)
        known = (
            MAV_CMD_SET_MESSAGE_INTERVAL,
            MAV_CMD_GET_MESSAGE_INTERVAL,
            MAV_CMD_REQUEST_MESSAGE,
            MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            MAV_CMD_GET_HOME_POSITION,
            MAV_CMD_DO_SET_MISSION_CURRENT,
            MAV_CMD_MISSION_START,
        )
        if cmd not in known:
            self.unsupported += 1
            return [(link, _ack(cmd, ap.MAV_RESULT_UNSUPPORTED, *src))]
        p1, p2 = params[0], params[1]
        if not all(math.isfinite(p) for p in (p1, p2)):
            self.malformed += 1
            return [(link, _ack(cmd, ap.MAV_RESULT_DENIED, *src))]

        def denied() -> Out:
            self.malformed += 1
            return [(link, _ack(cmd, ap.MAV_RESULT_DENIED, *src))]

        sched = self.schedules[link]
        msg_id = int(p1) if p1 == int(p1) and 0 <= p1 <= MAX_MESSAGE_ID else -1
        if cmd == MAV_CMD_SET_MESSAGE_INTERVAL:
            name = tm.STREAM_BY_ID.get(msg_id)
            if name is None:
                self.unsupported += 1
                return [(link, _ack(cmd, ap.MAV_RESULT_UNSUPPORTED, *src))]
            if not (p2 == -1 or 0 <= p2 <= tm.MAX_INTERVAL_US):
                return denied()
            sched.set_interval_us(name, p2, self.step_index)
            return [(link, _ack(cmd, ap.MAV_RESULT_ACCEPTED, *src))]
        if cmd == MAV_CMD_GET_MESSAGE_INTERVAL:
            if msg_id < 0:
                return denied()
            name = tm.STREAM_BY_ID.get(msg_id)
            interval = sched.interval_us(name) if name is not None else 0  # 0: not available
            reply = tm.mavlink.MAVLink_message_interval_message(msg_id & 0xFFFF, interval)
            return [(link, _ack(cmd, ap.MAV_RESULT_ACCEPTED, *src)), (link, reply)]
        if cmd == MAV_CMD_DO_SET_MISSION_CURRENT:
            ok = p1 == int(p1) and self.mission.set_current(int(p1))
            if not ok:
                return [(link, _ack(cmd, ap.MAV_RESULT_DENIED, *src))]
            return [(link, _ack(cmd, ap.MAV_RESULT_ACCEPTED, *src)), (None, self.mission.mission_current())]
        if cmd == MAV_CMD_MISSION_START:
            return self._mission_start(link, cmd, p1, src)
        if cmd == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            msg_id = MSG_ID_AUTOPILOT_VERSION
        elif cmd == MAV_CMD_GET_HOME_POSITION:
            msg_id = tm.STREAMS["HOME_POSITION"]
        msgs = self._build_by_id(msg_id)
        if not msgs:
            self.unsupported += 1
            return [(link, _ack(cmd, ap.MAV_RESULT_UNSUPPORTED, *src))]
        return [(link, _ack(cmd, ap.MAV_RESULT_ACCEPTED, *src)), *((link, m) for m in msgs)]

    def _mission_start(self, link: int, cmd: int, first: float, src: tuple[int, int]) -> Out:
        """MISSION_START: AUTO from item ``first`` (0: the current item, home counts as item 1)."""
        n = self.mission.count
        if n <= 1:
            return [(link, _ack(cmd, ap.MAV_RESULT_FAILED, *src))]
        if first != int(first) or not 0 <= first < n:
            self.malformed += 1
            return [(link, _ack(cmd, ap.MAV_RESULT_DENIED, *src))]
        seq = int(first) or max(1, self.mission.current)
        if self.mission.complete and first == 0:
            seq = 1  # a finished mission starts again from the beginning
        self.mission.set_current(seq)
        self.mission.reached = seq - 1 if seq > 1 else -1
        self.ap = ap.set_mode(self.ap_params, self.ap, Mode.AUTO, self.sim_time_s, self.state)
        self.mission.active = True
        return [(link, _ack(cmd, ap.MAV_RESULT_ACCEPTED, *src)), (None, self.mission.mission_current())]

    def _parameter(self, link: int, msg: Any) -> Out:
        p = self.ap_params
        tr = pm.handle((p.system_id, p.component_id), self.params, msg)
        self.params = tr.state
        if tr.changed:  # the next step uses the new values
            self.cfg = pm.config_from_table(self.cfg, tr.state)
            self.ap_params = autopilot_params(self.cfg)
            self.ap = ap.retime_failsafe(self.ap, p.setpoint_timeout_s, self.ap_params.setpoint_timeout_s)
            self.keeper = self._keeper(self.cfg)
        dest = None if tr.broadcast else link
        out: Out = [(dest, _param_value(v)) for v in tr.values]
        out.extend((None, tm.statustext(x.severity, x.text)) for x in tr.texts)
        return out

    def _request_data_stream(self, link: int, msg: Any) -> Out:
        if not self._for_us(msg):
            self.not_for_us += 1
            return []
        ok = self.schedules[link].set_group_rate(
            msg.req_stream_id, float(msg.req_message_rate), bool(msg.start_stop) and msg.req_message_rate > 0,
            self.step_index,
        )  # fmt: skip
        if not ok:
            self.malformed += 1
        return []

    # ---- navigation (AUTO, RTL, goto) ---------------------------------------------------------
    def waypoint_ned(self, item: MissionItem) -> tuple[float, float]:
        """NED position of a mission item (global items through ``[origin]``)."""
        if item.is_global:
            return geodetic_to_ned(self.origin, item.latitude_deg, item.longitude_deg)
        return item.north_m, item.east_m

    def _navigate(self, out: Out) -> None:
        """AUTO: reach the current item, advance, HOLD after the last one (see the module docstring)."""
        self.mission.active = self.ap.mode is Mode.AUTO
        if self.ap.mode is not Mode.AUTO:
            return
        m = self.mission
        if m.count <= 1:
            self.ap = ap.set_mode(self.ap_params, self.ap, Mode.HOLD, self.sim_time_s, self.state)
            return
        seq = min(max(1, m.current), m.count - 1)
        n, e = self.waypoint_ned(m.items[seq])
        if math.hypot(n - self.state.north_m, e - self.state.east_m) > self.ap_params.waypoint_radius_m:
            return
        m.mark_reached(seq)
        out.append((None, tm.mavlink.MAVLink_mission_item_reached_message(seq)))
        out.append((None, tm.statustext(ap.MAV_SEVERITY_INFO, f"Reached waypoint #{seq}")))
        out.append((None, m.mission_current()))
        if m.complete:
            out.append((None, tm.statustext(ap.MAV_SEVERITY_INFO, "Mission Complete")))
            self.ap = ap.set_mode(self.ap_params, self.ap, Mode.HOLD, self.sim_time_s, self.state)
            m.active = False

    def _reference(self) -> Any:
        a = self.ap
        radius = self.ap_params.waypoint_radius_m
        if a.mode is Mode.GUIDED and a.target is not None:
            t = a.target
            if t.goto and t.north_m is not None and t.east_m is not None:
                return reference_toward(t.north_m, t.east_m, self.state, radius)
            return reference_from_target(t, self.sim_time_s)
        if a.mode is Mode.RTL:
            return reference_toward(self.home_ned[0], self.home_ned[1], self.state, radius)
        if a.mode is Mode.AUTO and self.mission.count > 1:
            seq = min(max(1, self.mission.current), self.mission.count - 1)
            n, e = self.waypoint_ned(self.mission.items[seq])
            return reference_toward(n, e, self.state, radius)
        if a.hold is not None:
            return reference_from_hold(a.hold)
        return reference_from_hold(ap.HoldPoint.of(self.state))  # unreachable: a hold point is always set

    # ---- stepping -----------------------------------------------------------------------
    def _control(self) -> None:
        a = self.ap
        if not a.armed:
            self.allocation = self.zero_allocation
            self.tau = (0.0, 0.0, 0.0)
            return
        if a.mode is Mode.MANUAL:
            m = a.manual
            if m is None:
                tau_cmd = (0.0, 0.0, 0.0)
            else:
                xm, ym, nm = self.tau_max
                tau_cmd = (m.surge * xm, m.sway * ym, m.yaw * nm)
        else:
            ref = self._reference()
            tau_cmd = self.keeper.tau(ref, self.state, self.xi)
            if self.integral:
                self.xi = self.keeper.integrate(self.xi, ref, self.state, self.control_every * self.dt_s)
        self.allocation = self.allocator.allocate(tau_cmd)
        self.tau = self.allocation.tau_achieved

    def step(self, active_links: Sequence[bool] | None = None) -> Out:
        """Advance one plant step; returns the STATUSTEXTs and the telemetry due after it.

        ``active_links[i]`` False skips link ``i``'s telemetry (nobody to send to); its
        streams fire when it becomes active.
        """
        out: Out = []
        tr = ap.tick(self.ap_params, self.ap, self.sim_time_s, self.state)
        if tr.state is not self.ap:
            self.ap = tr.state
            out.extend((None, tm.statustext(x.severity, x.text)) for x in tr.texts)
        k = self.step_index
        if k % self.control_every == 0 or tr.texts:
            self._navigate(out)
            self._control()
        if self.environment is None:
            self.state = rk4_step(self.plant, self.state, self.tau, self.dt_s)
        else:
            self.state = rk4_step_env(self.plant, self.state, self.tau, self.dt_s, self.environment.flow)
            self.environment.advance()
        self._discharge()
        self.step_index = k + 1
        self._telemetry(out, active_links)
        return out

    def run_until(self, t_s: float, active_links: Sequence[bool] | None = None) -> Out:
        """Step until ``sim_time_s >= t_s`` (convenience for tests)."""
        out: Out = []
        while self.sim_time_s < t_s - 1e-12:
            out.extend(self.step(active_links))
        return out

    # ---- battery --------------------------------------------------------------------------
    def _discharge(self) -> None:
        b = self.cfg.battery
        thrust_n = sum(abs(f) for f in self.allocation.forces_n) if self.ap.armed else 0.0
        self.battery_power_w = b.idle_power_w + b.power_per_newton_w * thrust_n
        used = self.battery_used_wh + self.battery_power_w * self.dt_s / 3600.0
        self.battery_used_wh = min(b.capacity_wh, used)

    def battery(self) -> tm.Battery:
        """The battery now: remaining ``1 - E_used / capacity``, voltage linear in it, I = P / U."""
        b = self.cfg.battery
        frac = max(0.0, 1.0 - self.battery_used_wh / b.capacity_wh)
        volts = b.voltage_empty_v + frac * (b.voltage_full_v - b.voltage_empty_v)
        return tm.Battery(volts, self.battery_power_w / volts, self.battery_used_wh, math.floor(100 * frac))

    # ---- telemetry ----------------------------------------------------------------------
    def _telemetry(self, out: Out, active_links: Sequence[bool] | None) -> None:
        step = self.step_index
        cache: dict[str, list[Any]] = {}
        for i, sched in enumerate(self.schedules):
            if active_links is not None and not active_links[i]:
                continue
            for name in sched.due(step):
                msgs = cache.get(name)
                if msgs is None:
                    msgs = self.build(name)
                    cache[name] = msgs
                out.extend((i, m) for m in msgs)

    def _build_by_id(self, msg_id: int) -> list[Any]:
        name = tm.STREAM_BY_ID.get(msg_id)
        return self.build(name) if name is not None else []

    def build(self, name: str) -> list[Any]:
        """The current value of stream ``name`` (one message; several for the counters)."""
        s = self.state
        a = self.ap
        if name == "HEARTBEAT":
            return [tm.heartbeat(a.base_mode, int(a.mode), a.system_status)]
        if name == "ATTITUDE":
            return [tm.attitude(self.time_boot_ms, s)]
        if name == "LOCAL_POSITION_NED":
            return [tm.local_position_ned(self.time_boot_ms, s)]
        if name == "GLOBAL_POSITION_INT":
            geo = self._geodetic()
            return [tm.global_position_int(self.time_boot_ms, s, geo, self.home.altitude_m)]
        if name == "SYS_STATUS":
            return [tm.sys_status(self.counts(), self.battery())]
        if name == "GPS_RAW_INT":
            geo = self._geodetic()
            return [tm.gps_raw_int(self.time_usec, s, geo)]
        if name == "BATTERY_STATUS":
            return [tm.battery_status(self.battery())]
        if name == "EXTENDED_SYS_STATE":
            return [tm.extended_sys_state()]
        if name == "AUTOPILOT_VERSION":
            return [tm.autopilot_version(self.ap_params.system_id)]
        if name == "VFR_HUD":
            throttle = min(100, round(100 * abs(self.tau[0]) / self.tau_max[0]))
            return [tm.vfr_hud(s, throttle)]
        if name == "HOME_POSITION":
            return [tm.home_position(self.time_usec, self.home, self.home_ned)]
        if name == "GPS_GLOBAL_ORIGIN":
            return [tm.gps_global_origin(self.time_usec, self.origin)]
        if name == "SERVO_OUTPUT_RAW":
            return [tm.servo_output_raw(self.time_usec, self.allocation.forces_n, self.thrusters.k, a.armed)]
        if name == "ACTUATOR_OUTPUT_STATUS":
            return [tm.actuator_output_status(self.time_usec, self.allocation.u, self.allocation.angles_rad)]
        if name == "MISSION_CURRENT":
            return [self.mission.mission_current()]
        if name == "NAMED_VALUE_INT":
            return tm.named_value_ints(self.time_boot_ms, self.counts())
        raise KeyError(name)

    def _geodetic(self) -> tm.Geodetic:
        """The geodetic position of the current state (computed once per state: GLOBAL_POSITION_INT
        and GPS_RAW_INT of one step share it)."""
        s = self.state
        if self._geo_state is not s:
            self._geo = tm.ned_to_geodetic(s.north_m, s.east_m, self.origin)
            self._geo_state = s
        return self._geo

    def snapshot(self) -> tuple[int, VesselState, ap.AutopilotState]:
        """``(step_index, state, autopilot state)`` - comparable between runs."""
        return (self.step_index, self.state, dataclasses.replace(self.ap))


def autopilot_params(cfg: SilConfig) -> AutopilotParams:
    """The autopilot's ids, failsafe timeout and setpoint limits from ``cfg``."""
    a = cfg.autopilot
    return AutopilotParams(
        system_id=cfg.mavlink.system_id,
        component_id=cfg.mavlink.component_id,
        setpoint_timeout_s=a.setpoint_timeout_s,
        max_setpoint_distance_m=a.max_setpoint_distance_m,
        max_setpoint_speed_mps=a.max_setpoint_speed_mps,
        max_setpoint_yaw_rate_rps=a.max_setpoint_yaw_rate_rps,
        waypoint_radius_m=a.waypoint_radius_m,
        origin=GeodeticOrigin(cfg.origin.latitude_deg, cfg.origin.longitude_deg, cfg.origin.altitude_m),
    )


def _type_of(msg: Any) -> str:
    try:
        return str(msg.get_type())
    except Exception:
        return type(msg).__name__


def _param_value(v: pm.ParamValue) -> Any:
    return tm.mavlink.MAVLink_param_value_message(v.name.encode(), v.value, v.param_type, v.count, v.index)


def _ack(command: int, result: int, target_system: int = 0, target_component: int = 0) -> Any:
    return tm.mavlink.MAVLink_command_ack_message(command, result, 0, 0, target_system, target_component)
