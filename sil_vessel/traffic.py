"""Simulated traffic for the software-in-the-loop vessel, published on Zenoh as AIS-like tracks.

Two parts:

* :class:`TrafficModel` (no I/O, no clock): the scenario's obstacles move at constant velocity
  from t = 0 (thesis section 7.1; :meth:`guidance_service.sim.scenario.Scenario.obstacles_at`)
  and are *reported* on a fixed schedule in simulated time. Track ``i`` is reported at
  ``t_ik = phase_i + k T`` (k = 0, 1, ...), ``T = report_interval_s``, with
  ``phase_i = i T / n`` when ``stagger`` (reports spread over the interval like asynchronous
  AIS transmitters) or 0. Each report may be dropped (``drop_probability``) and gets Gaussian
  position noise (standard deviation ``position_noise_m`` in north and in east). The random
  draws of report ``k`` of track ``id`` come from their own generator seeded by
  ``(seed, id, k)``: the output depends only on the seed and the simulated times, not on how
  often or how irregularly the model is polled.
* :class:`TrafficPublisher`: puts the due tracks on ``<key_prefix>/<source>/<track_id>`` with
  encoding ``application/protobuf`` (schema ``seaguide.v1.Track``) and never raises on a put
  failure (it counts and logs them).

When one poll covers several reports of the same track (a stall, or a coarse poll), only the
latest is returned: a burst of stale positions is useless to a receiver.
"""

from __future__ import annotations

import logging
import math
import random
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from guidance_service.bus.keys import track_key
from guidance_service.geodesy import GeodeticOriginLike
from guidance_service.identifiers import check_chunk, check_prefix
from guidance_service.params.schema import ParamError, field_spec
from guidance_service.sim.scenario import ObstacleSpec, Scenario
from guidance_service.tracks.params import DEFAULT_TRACKS_PREFIX
from guidance_service.wire.codec import (
    encode_track,
    encode_track_json,
    track_from_obstacle,
    track_identity,
)
from guidance_service.wire.track_pb2 import NavigationalStatus, TimeBase, Track
from guidance_service.world import Obstacle, OwnShip

log = logging.getLogger(__name__)

#: tolerance (in report periods) so that a poll at exactly ``t_ik`` includes report k
_SCHEDULE_EPS = 1e-9
_MOVING_MPS = 1e-9
_UNDER_WAY = NavigationalStatus.NAVIGATIONAL_STATUS_UNDER_WAY_USING_ENGINE
_UNSPECIFIED = NavigationalStatus.NAVIGATIONAL_STATUS_UNSPECIFIED


@dataclass(frozen=True, slots=True)
class TrafficParams:
    """The ``[traffic]`` table of the ``sil-vessel`` config."""

    report_interval_s: float = field_spec(
        1.0, lo=0.01, hi=3600.0, unit="s", doc="simulated time between reports of one track (AIS A: 2-10 s)"
    )
    position_noise_m: float = field_spec(
        0.0, lo=0.0, hi=1000.0, unit="m", doc="std. dev. of Gaussian noise on north and on east"
    )
    drop_probability: float = field_spec(0.0, lo=0.0, hi=1.0, doc="probability that a report is not sent")
    seed: int = field_spec(0, lo=0, hi=2**63 - 1, doc="seed of the noise and drop draws")
    stagger: bool = field_spec(True, doc="spread the tracks' reports over the interval")
    key_prefix: str = field_spec(DEFAULT_TRACKS_PREFIX, doc="tracks are put on <key_prefix>/<source>/<id>")
    source: str = field_spec("sil", doc="the Track.source and key chunk of the simulated traffic")
    publish_own: bool = field_spec(False, doc="also publish the vessel itself as a track")
    own_track_id: str = field_spec("own", doc="track id of the vessel itself")
    own_radius_m: float = field_spec(1.5, lo=0.0, hi=1000.0, unit="m", doc="keep-out radius of the own track")

    def validate(self) -> None:
        for key, check in (
            ("key_prefix", lambda: check_prefix(self.key_prefix)),
            ("source", lambda: check_chunk(self.source, "source")),
            ("own_track_id", lambda: check_chunk(self.own_track_id, "own_track_id")),
        ):
            try:
                check()
            except ValueError as exc:
                raise ParamError(key, str(exc)) from None


def _as_obstacle(o: ObstacleSpec | Obstacle) -> Obstacle:
    return o.to_obstacle() if isinstance(o, ObstacleSpec) else o


class TrafficModel:
    """Which tracks are due at a simulated time (see the module docstring).

    ``obstacles`` are the scenario's ``ObstacleSpec`` (or world-model ``Obstacle``) at t = 0.
    The only state is the poll cursor of :meth:`due` / :meth:`own_track`; :meth:`reports_between`
    is a pure function of its arguments.
    """

    def __init__(
        self,
        obstacles: Sequence[ObstacleSpec | Obstacle],
        report_interval_s: float = 1.0,
        position_noise_m: float = 0.0,
        drop_probability: float = 0.0,
        seed: int = 0,
        *,
        stagger: bool = True,
        source: str = "sil",
        own_track_id: str = "own",
        own_radius_m: float = 1.5,
    ) -> None:
        for name, value in (("report_interval_s", report_interval_s), ("position_noise_m", position_noise_m)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
        if report_interval_s <= 0.0:
            raise ValueError(f"report_interval_s must be > 0, got {report_interval_s}")
        if position_noise_m < 0.0:
            raise ValueError(f"position_noise_m must be >= 0, got {position_noise_m}")
        if not 0.0 <= drop_probability <= 1.0:
            raise ValueError(f"drop_probability must be in [0, 1], got {drop_probability}")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise ValueError(f"seed must be an integer, got {seed!r}")
        self.obstacles: tuple[Obstacle, ...] = tuple(_as_obstacle(o) for o in obstacles)
        ids = [o.id for o in self.obstacles]
        for i in ids:
            check_chunk(i, "obstacle id")
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate obstacle ids: {sorted({i for i in ids if ids.count(i) > 1})}")
        check_chunk(source, "source")
        check_chunk(own_track_id, "own_track_id")
        if own_track_id in ids:
            raise ValueError(f"own_track_id {own_track_id!r} is also an obstacle id")
        self.report_interval_s = float(report_interval_s)
        self.position_noise_m = float(position_noise_m)
        self.drop_probability = float(drop_probability)
        self.seed = seed
        self.source = source
        self.own_track_id = own_track_id
        self.own_radius_m = float(own_radius_m)
        n = len(self.obstacles)
        self.phases_s: tuple[float, ...] = tuple(
            (i * self.report_interval_s / n if stagger else 0.0) for i in range(n)
        )
        self._cursor_s: float | None = None
        self._own_cursor_s: float | None = None

    @classmethod
    def from_params(cls, obstacles: Sequence[ObstacleSpec | Obstacle], params: TrafficParams) -> TrafficModel:
        return cls(
            obstacles,
            params.report_interval_s,
            params.position_noise_m,
            params.drop_probability,
            params.seed,
            stagger=params.stagger,
            source=params.source,
            own_track_id=params.own_track_id,
            own_radius_m=params.own_radius_m,
        )

    @classmethod
    def from_scenario(cls, scenario: Scenario, params: TrafficParams | None = None) -> TrafficModel:
        return cls.from_params(scenario.obstacles, params or TrafficParams())

    # ------------------------------------------------------------------ schedule

    def _index(self, t_s: float | None, phase_s: float) -> int:
        """Index of the latest report at or before ``t_s`` (-1 if none)."""
        if t_s is None or t_s < phase_s:
            return -1
        return math.floor((t_s - phase_s) / self.report_interval_s + _SCHEDULE_EPS)

    def _draw(self, track_id: str, k: int) -> tuple[bool, float, float]:
        """(dropped, noise north, noise east) of report k of a track."""
        if self.drop_probability == 0.0 and self.position_noise_m == 0.0:
            return False, 0.0, 0.0
        rng = random.Random(f"seaguide.traffic:{self.seed}:{track_id}:{k}")
        dropped = rng.random() < self.drop_probability
        sigma = self.position_noise_m
        dn = rng.gauss(0.0, sigma) if sigma > 0.0 else 0.0
        de = rng.gauss(0.0, sigma) if sigma > 0.0 else 0.0
        return dropped, dn, de

    def _report(
        self,
        obstacle: Obstacle,
        t_s: float,
        k: int,
        origin: GeodeticOriginLike | None,
        heading_rad: float | None,
        yaw_rate_rps: float,
        status: int,
    ) -> Track | None:
        dropped, dn, de = self._draw(obstacle.id, k)
        if dropped:
            return None
        noisy = Obstacle(
            obstacle.id,
            obstacle.north_m + dn,
            obstacle.east_m + de,
            obstacle.velocity_north_mps,
            obstacle.velocity_east_mps,
            obstacle.radius_m,
        )
        return track_from_obstacle(
            noisy,
            timestamp_s=t_s,
            source=self.source,
            time_base=TimeBase.TIME_BASE_SIMULATION,
            origin=origin,
            heading_rad=heading_rad,
            yaw_rate_rps=yaw_rate_rps,
            navigational_status=status,
            report_interval_s=self.report_interval_s,
        )

    def reports_between(
        self, after_s: float | None, until_s: float, origin: GeodeticOriginLike | None = None
    ) -> list[Track]:
        """The obstacle reports with ``after_s < t_ik <= until_s`` (latest per track, in obstacle
        order), each at its own report time; ``after_s=None`` means from the start."""
        if not math.isfinite(until_s) or (after_s is not None and not math.isfinite(after_s)):
            raise ValueError(f"simulated time must be finite, got ({after_s}, {until_s})")
        out: list[Track] = []
        for obstacle, phase in zip(self.obstacles, self.phases_s, strict=True):
            k = self._index(until_s, phase)
            if k < 0 or k <= self._index(after_s, phase):
                continue
            t_k = phase + k * self.report_interval_s
            at = obstacle.predicted(t_k)
            moving = at.speed_mps > _MOVING_MPS
            heading = at.course_rad if moving else None
            status = _UNDER_WAY if moving else _UNSPECIFIED
            track = self._report(at, t_k, k, origin, heading, 0.0, status)
            if track is not None:
                out.append(track)
        return out

    def due(self, sim_time_s: float, origin: GeodeticOriginLike | None = None) -> list[Track]:
        """Reports that fell due since the previous call (all reports up to ``sim_time_s`` on the
        first call). A time earlier than the previous call's returns nothing."""
        if self._cursor_s is not None and sim_time_s < self._cursor_s:
            return []
        tracks = self.reports_between(self._cursor_s, sim_time_s, origin)
        self._cursor_s = sim_time_s
        return tracks

    def own_track(
        self,
        sim_time_s: float,
        own: OwnShip,
        *,
        yaw_rate_rps: float = 0.0,
        origin: GeodeticOriginLike | None = None,
    ) -> Track | None:
        """The vessel itself as a track, when its report is due (same interval, phase 0).

        The report carries ``own`` as given (the state at ``sim_time_s``) plus the same noise
        and drop model; ``None`` when nothing is due or the report is dropped.
        """
        if not math.isfinite(sim_time_s):
            raise ValueError(f"simulated time must be finite, got {sim_time_s}")
        if self._own_cursor_s is not None and sim_time_s < self._own_cursor_s:
            return None
        k = self._index(sim_time_s, 0.0)
        prev = self._index(self._own_cursor_s, 0.0)
        self._own_cursor_s = sim_time_s
        if k < 0 or k <= prev:
            return None
        obstacle = Obstacle(
            self.own_track_id,
            own.north_m,
            own.east_m,
            own.velocity_north_mps,
            own.velocity_east_mps,
            self.own_radius_m,
        )
        return self._report(obstacle, sim_time_s, k, origin, own.heading_rad, yaw_rate_rps, _UNDER_WAY)


class TrafficPublisher:
    """Puts a :class:`TrafficModel`'s due tracks on Zenoh. Never raises on a put failure.

    ``session`` is an open ``zenoh.Session`` (see ``guidance_service.bus.session``).
    ``encoding`` is ``"protobuf"`` (default) or ``"json"`` (the proto3 JSON mapping, for
    debugging). Counters: ``published``, ``put_failures``, ``last_error``.
    """

    def __init__(
        self,
        session: Any,
        model: TrafficModel,
        key_prefix: str = DEFAULT_TRACKS_PREFIX,
        source: str = "sil",
        *,
        encoding: str = "protobuf",
    ) -> None:
        import zenoh

        check_prefix(key_prefix, "key_prefix")
        check_chunk(source, "source")
        if encoding not in ("protobuf", "json"):
            raise ValueError(f"encoding must be 'protobuf' or 'json', got {encoding!r}")
        self.session = session
        self.model = model
        self.key_prefix = key_prefix
        self.source = source
        self._json = encoding == "json"
        base = zenoh.Encoding.APPLICATION_JSON if self._json else zenoh.Encoding.APPLICATION_PROTOBUF
        self._encoding = base.with_schema(Track.DESCRIPTOR.full_name)
        self._publishers: dict[str, Any] = {}
        self.published = 0
        self.put_failures = 0
        self.last_error = ""

    def publish(self, track: Track) -> bool:
        """Put one track (its ``source`` set to this publisher's); False (counted) on failure."""
        try:
            track.source = self.source
            payload = encode_track_json(track) if self._json else encode_track(track)
            key = track_key(self.source, track_identity(track), self.key_prefix)
            publisher = self._publishers.get(key)
            if publisher is None:
                publisher = self.session.declare_publisher(key, encoding=self._encoding)
                self._publishers[key] = publisher
            publisher.put(payload)
        except Exception as exc:
            self.put_failures += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            if self.put_failures == 1 or self.put_failures % 100 == 0:
                log.warning("traffic put failed (%d so far): %s", self.put_failures, self.last_error)
            return False
        self.published += 1
        return True

    def publish_due(
        self,
        sim_time_s: float,
        origin: GeodeticOriginLike | None = None,
        own: OwnShip | None = None,
        *,
        own_yaw_rate_rps: float = 0.0,
    ) -> int:
        """Publish the tracks due at ``sim_time_s`` (and the own track when ``own`` is given and
        due); returns how many were put successfully."""
        tracks = self.model.due(sim_time_s, origin)
        if own is not None:
            own_track = self.model.own_track(sim_time_s, own, yaw_rate_rps=own_yaw_rate_rps, origin=origin)
            if own_track is not None:
                tracks.append(own_track)
        return sum(self.publish(t) for t in tracks)

    def close(self) -> None:
        """Undeclare the publishers (the session stays open)."""
        for publisher in self._publishers.values():
            try:
                publisher.undeclare()
            except Exception as exc:  # already closed session
                log.debug("undeclare failed: %s", exc)
        self._publishers.clear()
