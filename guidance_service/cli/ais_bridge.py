"""``ais-bridge``: NMEA 0183 AIS from receivers -> one ``Track`` per vessel on Zenoh.

::

    ais-bridge [--config FILE] [--nmea SOURCE]... [--pace recorded|max] [--origin LAT,LON]
               [--max-range-km KM] [--zenoh-listen EP]... [--zenoh-connect EP]...
               [--record-mcap PATH] [--check-config]

SOURCE is ``udp:HOST:PORT`` (repeatable), ``tcp:HOST:PORT``, ``serial:DEVICE,BAUD`` or
``file:PATH`` (:mod:`guidance_service.ais.sources`). Tracks go to
``<key_prefix>/<source>/<MMSI, 9 digits>`` (default ``seaguide/tracks/ais/...``). Flags replace
config keys. Once every source is open, one line ``ready: SOURCE=ADDRESS ...`` is printed on
stdout (a UDP port 0 shows the port bound). A status line is redrawn on a terminal (stderr), or
printed every ``status_interval_s`` otherwise; on exit (SIGTERM, SIGINT, or every source ended)
a final ``summary {json}`` line. Exit status: 0, 2 for a bad flag or configuration, 1 when a
source or the bus cannot be opened. Design: ``docs/ais.md``.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from guidance_service.bus.session import ZenohParams
from guidance_service.cli.common import OneLineArgumentParser, fail
from guidance_service.identifiers import check_chunk, check_prefix
from guidance_service.params.schema import ParamError, field_spec, from_mapping, to_mapping
from guidance_service.tracks.params import DEFAULT_TRACKS_PREFIX

PROG = "ais-bridge"
FLAG_KEYS = {
    "--nmea": "sources",
    "--pace": "pace",
    "--origin": "origin_deg",
    "--max-range-km": "max_range_km",
    "--zenoh-listen": "zenoh.listen",
    "--zenoh-connect": "zenoh.connect",
    "--record-mcap": "record_mcap",
}


@dataclass(frozen=True, slots=True)
class AisBridgeConfig:
    """The configuration of ``ais-bridge`` (``deploy/ais-bridge.toml``)."""

    sources: tuple[str, ...] = field_spec(
        ("udp:127.0.0.1:10110",), doc="NMEA sources: udp:HOST:PORT, tcp:HOST:PORT, serial:DEV,BAUD, file:PATH"
    )
    pace: str = field_spec("max", choices=("recorded", "max"), doc="file sources: tag-block time or at once")
    origin_deg: tuple[float, ...] = field_spec(
        (), doc="LAT, LON of the local NED origin for north_m/east_m (and max_range_km); empty = none"
    )
    max_range_km: float = field_spec(
        0.0, lo=0.0, hi=20000.0, unit="km", doc="drop vessels farther from the origin; 0 = off"
    )
    source: str = field_spec("ais", doc="Track.source and key chunk")
    key_prefix: str = field_spec(DEFAULT_TRACKS_PREFIX, doc="tracks go to <key_prefix>/<source>/<mmsi>")
    fragment_timeout_s: float = field_spec(
        2.0, lo=0.1, hi=60.0, unit="s", doc="an incomplete multi-sentence message is dropped after this"
    )
    max_pending_fragments: int = field_spec(64, lo=1, hi=100000, doc="incomplete messages held at most")
    max_static: int = field_spec(100000, lo=1, hi=10_000_000, doc="vessels whose static data is kept")
    queue_capacity: int = field_spec(100000, lo=1, hi=10_000_000, doc="lines queued at most (then dropped)")
    status_interval_s: float = field_spec(
        10.0, lo=0.0, hi=86400.0, unit="s", doc="status line period when stderr is not a terminal; 0 = off"
    )
    record_mcap: str = field_spec("", doc="record everything published to this MCAP file; '' = off")
    zenoh: ZenohParams = field_spec(
        ZenohParams(connect=("tcp/127.0.0.1:7447",)), doc="Zenoh bus (loopback by default)"
    )

    def validate(self) -> None:
        from guidance_service.ais.sources import parse_source

        if not self.sources:
            raise ParamError("sources", "at least one NMEA source is needed")
        for i, s in enumerate(self.sources):
            try:
                parse_source(s)
            except ValueError as exc:
                raise ParamError(f"sources[{i}]", str(exc)) from None
        if self.origin_deg:
            if len(self.origin_deg) != 2:
                raise ParamError("origin_deg", f"expected LAT, LON, got {len(self.origin_deg)} values")
            lat, lon = self.origin_deg
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise ParamError("origin_deg", f"({lat}, {lon}) is not a latitude, longitude in degrees")
        if self.max_range_km > 0.0 and not self.origin_deg:
            raise ParamError("max_range_km", "needs origin_deg (--origin LAT,LON)")
        for key, fn in (("source", check_chunk), ("key_prefix", check_prefix)):
            try:
                fn(getattr(self, key), key)
            except ValueError as exc:
                raise ParamError(key, str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    p = OneLineArgumentParser(prog=PROG, description="NMEA 0183 AIS -> seaguide Tracks on Zenoh")
    p.add_argument("--config", metavar="FILE", help="TOML configuration (deploy/ais-bridge.toml)")
    p.add_argument("--check-config", action="store_true", help="print the effective configuration and exit")
    p.add_argument(
        "--nmea", metavar="SOURCE", action="append", help="NMEA source (repeatable; replaces sources)"
    )
    p.add_argument("--pace", choices=("recorded", "max"), help="file sources: recorded pace or at once")
    p.add_argument("--origin", metavar="LAT,LON", help="origin of north_m/east_m (and --max-range-km)")
    p.add_argument("--max-range-km", type=float, metavar="KM", help="drop vessels farther than this")
    p.add_argument("--zenoh-listen", metavar="ENDPOINT", action="append", help="zenoh listen endpoint")
    p.add_argument("--zenoh-connect", metavar="ENDPOINT", action="append", help="zenoh connect endpoint")
    p.add_argument("--record-mcap", metavar="PATH", help="record what is published to an MCAP file")
    return p


def _origin(text: str) -> list[float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return [float(parts[0]), float(parts[1])]
    except ValueError:
        raise ValueError(f"--origin {text!r} is not LAT,LON") from None


def load_config(path: str | None, overrides: Mapping[str, Any]) -> AisBridgeConfig:
    """File (or defaults) + dotted-key overrides, validated (``ParamError`` naming the key)."""
    from guidance_service.params.load import read_toml

    data = read_toml(path) if path else {}
    for dotted, value in overrides.items():
        *tables, key = dotted.split(".")
        node = data
        for t in tables:
            sub = node.get(t)
            if not isinstance(sub, dict):
                sub = node[t] = {}
            node = sub
        node[key] = value
    return from_mapping(AisBridgeConfig, data)


def overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for flag, key in FLAG_KEYS.items():
        v = getattr(args, flag.lstrip("-").replace("-", "_"))
        if v is None or (isinstance(v, list) and not v):
            continue
        out[key] = _origin(v) if flag == "--origin" else v
    return out


class Status:
    """The status line (pure text of the counters)."""

    @staticmethod
    def line(core: Any, published: int, failures: int, dropped: int) -> str:
        rej = core.rejected
        total = sum(rej.values())
        top = ",".join(f"{k}:{v}" for k, v in sorted(rej.items(), key=lambda kv: -kv[1]) if v)[:80]
        return (
            f"sentences={core.sentences} messages={core.messages} published={published} "
            f"vessels={len(core.static)}/{core.reports} rejected={total}{(' (' + top + ')') if top else ''} "
            f"put_failures={failures} queue_dropped={dropped}"
        )


def summary(core: Any, pub: Any, queue: Any, sources: Sequence[Any]) -> dict[str, Any]:
    """The counters as a JSON-able dict (the ``summary`` line)."""
    return {
        "sentences": core.sentences,
        "messages": core.messages,
        "messages_by_type": {str(k): v for k, v in sorted(core.by_type.items())},
        "reports": core.reports,
        "published": pub.published if pub is not None else 0,
        "put_failures": pub.put_failures if pub is not None else 0,
        "rejected": core.rejected,
        "queue_dropped": queue.dropped,
        "static_vessels": len(core.static),
        "sources": {
            s.spec.text: {"lines": s.lines, "errors": s.errors, "last_error": s.last_error} for s in sources
        },
    }


def run(cfg: AisBridgeConfig, stop: threading.Event, out: Any = None, err: Any = None) -> int:
    """Open the sources and the bus, bridge until ``stop`` or every source ended."""
    from guidance_service.ais.merge import BridgeCore
    from guidance_service.ais.publish import TrackPublisher
    from guidance_service.ais.sources import LineQueue, Source, parse_source
    from guidance_service.geodesy import GeodeticOrigin

    out = out or sys.stdout
    err = err or sys.stderr
    origin = GeodeticOrigin(cfg.origin_deg[0], cfg.origin_deg[1], 0.0) if cfg.origin_deg else None
    core = BridgeCore(
        origin=origin, max_range_m=cfg.max_range_km * 1000.0, source=cfg.source, max_static=cfg.max_static,
        max_pending=cfg.max_pending_fragments, fragment_timeout_s=cfg.fragment_timeout_s,
    )  # fmt: skip
    queue = LineQueue(cfg.queue_capacity)
    sources = [Source(parse_source(s), queue, pace=cfg.pace) for s in cfg.sources]
    recorder = None
    try:
        session = cfg.zenoh.open()
    except Exception as exc:
        print(f"{PROG}: error: cannot open the Zenoh bus: {exc}", file=err)
        return 1
    pub = None
    try:
        if cfg.record_mcap:
            from guidance_service.recording.mcap_writer import McapRecorder, ZenohRecorder

            try:
                mcap = McapRecorder(cfg.record_mcap, tracks_prefix=cfg.key_prefix)
            except OSError as exc:
                print(f"{PROG}: error: cannot write {cfg.record_mcap}: {exc}", file=err)
                return 1
            recorder = ZenohRecorder(session, mcap, [f"{cfg.key_prefix}/{cfg.source}/*"])
        pub = TrackPublisher(session, cfg.key_prefix)
        for s in sources:
            try:
                s.start()
            except (OSError, ValueError) as exc:
                print(f"{PROG}: error: cannot open {s.spec.text}: {exc}", file=err)
                return 1
        ready = " ".join(f"{s.spec.kind}={s.address}" for s in sources)
        print(f"ready: {ready}", file=out, flush=True)
        tty = hasattr(err, "isatty") and err.isatty()
        next_status = time.monotonic() + (0.0 if tty else cfg.status_interval_s)  # a terminal: at once
        while not stop.is_set():
            items = queue.get_all(0.1)
            for i in range(0, len(items), 256):
                for r in core.feed_many(items[i : i + 256]):
                    pub.publish(r)
            mono = time.monotonic()
            core.expire(mono)
            if (tty or cfg.status_interval_s > 0) and mono >= next_status:
                text = Status.line(core, pub.published, pub.put_failures, queue.dropped)
                if tty:
                    err.write("\r" + text[:200].ljust(120))
                else:
                    err.write(f"status {text}\n")
                err.flush()
                next_status = mono + (1.0 if tty else cfg.status_interval_s)
            if not items and all(s.done.is_set() for s in sources) and not len(queue):
                break
        if tty:
            err.write("\n")
        return 0
    finally:
        for s in sources:
            s.stop()
        print(
            "summary " + json.dumps(summary(core, pub, queue, sources), sort_keys=True), file=err, flush=True
        )
        if pub is not None:
            pub.close()
        if recorder is not None:
            recorder.close()
        session.close()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ais-bridge``; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        overrides = overrides_from_args(args)
        cfg = load_config(args.config, overrides)
    except (ParamError, ValueError) as exc:
        return fail(PROG, str(exc))
    if args.check_config:
        sys.stdout.write(json.dumps(to_mapping(cfg), indent=1) + "\n")
        return 0
    stop = threading.Event()

    def _on_signal(_signum: int, _frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, _on_signal)
    signal.signal(signal.SIGINT, _on_signal)
    return run(cfg, stop)


if __name__ == "__main__":
    raise SystemExit(main())
