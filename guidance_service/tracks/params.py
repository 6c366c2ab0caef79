"""Parameters of the track table (the ``[tracks]`` table of the ``guidance-service`` config)."""

from __future__ import annotations

from dataclasses import dataclass

from guidance_service.identifiers import check_chunk, check_prefix
from guidance_service.params.schema import ParamError, field_spec

#: tracks arrive on ``<prefix>/<source>/<id>`` (the bus key layout, :mod:`guidance_service.bus.keys`)
DEFAULT_TRACKS_PREFIX = "seaguide/tracks"
TIME_BASES = ("any", "simulation", "unix_utc")


@dataclass(frozen=True, slots=True)
class TrackTableParams:
    """Validation, expiry and capacity of the track table (see :mod:`guidance_service.tracks.table`).

    Times are on the daemon's clock (the ``now_s`` the caller passes): simulated seconds behind
    the SIL, Unix UTC seconds on a real vessel.
    """

    key_prefix: str = field_spec(DEFAULT_TRACKS_PREFIX, doc="tracks arrive on <key_prefix>/<source>/<id>")
    time_base: str = field_spec(
        "any",
        choices=TIME_BASES,
        doc="clock of now_s; a track stamped on another (specified) clock is rejected (time_base_mismatch)",
    )
    max_age_s: float = field_spec(
        60.0, lo=0.0, lo_open=True, hi=86400.0, unit="s", doc="reject reports older than this (too_old)"
    )
    max_future_s: float = field_spec(
        2.0, lo=0.0, hi=3600.0, unit="s", doc="reject reports stamped further ahead (future_timestamp)"
    )
    expiry_multiple: float = field_spec(
        3.0, lo=1.0, hi=1000.0, doc="a track expires after this many report intervals without an update"
    )
    default_report_interval_s: float = field_spec(
        10.0, lo=0.0, lo_open=True, hi=3600.0, unit="s", doc="interval assumed when a track gives none"
    )
    min_expiry_s: float = field_spec(
        1.0, lo=0.0, hi=3600.0, unit="s", doc="a track never expires sooner than this after its report"
    )
    max_expiry_s: float = field_spec(
        600.0, lo=0.0, lo_open=True, hi=86400.0, unit="s", doc="a track always expires this long after it"
    )
    max_speed_mps: float = field_spec(
        30.0, lo=0.0, lo_open=True, hi=1000.0, unit="m/s", doc="jump check: fastest credible displacement"
    )
    jump_tolerance_m: float = field_spec(
        10.0, lo=0.0, hi=100000.0, unit="m", doc="jump check: position noise allowed on top of max_speed_mps"
    )
    max_tracks: int = field_spec(1000, lo=1, hi=1_000_000, doc="bound on the table size (too_many_tracks)")
    max_tracks_per_source: int = field_spec(
        500, lo=1, hi=1_000_000, doc="bound on the tracks of one source (source_quota)"
    )
    max_report_interval_s: float = field_spec(
        180.0,
        lo=0.0,
        lo_open=True,
        hi=3600.0,
        unit="s",
        doc="a claimed report_interval_s above this counts as this for expiry (AIS's slowest: 3 min)",
    )
    priority_horizon_s: float = field_spec(
        120.0,
        lo=0.0,
        hi=3600.0,
        unit="s",
        doc="when full: tracks ranked by their closest approach to own ship within this horizon",
    )
    own_ids: tuple[str, ...] = field_spec(
        (), doc="track identities of the own vessel (id, or 9-digit MMSI), filtered out (own_vessel)"
    )
    default_radius_m: float = field_spec(
        1.5, lo=0.0, hi=10000.0, unit="m", doc="keep-out radius r_i (eq. (5.2)) of a track that gives none"
    )
    latitude_range_deg: tuple[float, float] = field_spec(
        (-90.0, 90.0), lo=-90.0, hi=90.0, length=2, unit="deg", doc="accepted latitudes [lo, hi]"
    )
    longitude_range_deg: tuple[float, float] = field_spec(
        (-180.0, 180.0), lo=-180.0, hi=180.0, length=2, unit="deg", doc="accepted longitudes [lo, hi]"
    )
    speed_range_mps: tuple[float, float] = field_spec(
        (0.0, 50.0), lo=0.0, hi=100.0, length=2, unit="m/s", doc="accepted speeds over ground [lo, hi]"
    )
    recent_rejections: int = field_spec(16, lo=1, hi=10000, doc="rejections kept with their detail")
    queue_capacity: int = field_spec(
        20000, lo=1, hi=10_000_000, doc="ingest queue bound; the oldest payloads are dropped beyond it"
    )
    queue_max_bytes: int = field_spec(
        64 * 1024 * 1024,
        lo=65536,
        hi=1 << 34,
        unit="B",
        doc="ingest queue bound on the queued payload bytes; the oldest are dropped beyond it",
    )
    drain_max_items: int = field_spec(
        1000, lo=1, hi=10_000_000, doc="payloads ingested per planning step at most"
    )
    drain_time_budget_s: float = field_spec(
        0.002,
        lo=0.0,
        lo_open=True,
        hi=1.0,
        unit="s",
        doc="CPU time per planning step spent ingesting at most",
    )

    def validate(self) -> None:
        """Raise ``ParamError`` naming the key for inconsistent values."""
        try:
            check_prefix(self.key_prefix, "key_prefix")
        except ValueError as exc:
            raise ParamError("key_prefix", str(exc)) from None
        for i, own in enumerate(self.own_ids):
            try:
                check_chunk(own, "own id")
            except ValueError as exc:
                raise ParamError(f"own_ids[{i}]", str(exc)) from None
        for name in ("latitude_range_deg", "longitude_range_deg", "speed_range_mps"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ParamError(name, f"lower bound {lo} above upper bound {hi}")
        if self.min_expiry_s > self.max_expiry_s:
            raise ParamError("min_expiry_s", f"{self.min_expiry_s} > max_expiry_s {self.max_expiry_s}")
