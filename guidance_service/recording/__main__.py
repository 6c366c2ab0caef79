"""``python -m guidance_service.recording FILE.mcap``: the schemas, channels and message counts of
a recording (what ``mcap info`` shows), read with the ``mcap`` Python reader. Exit 2 for a file
that is not MCAP."""

from __future__ import annotations

import sys
from collections.abc import Sequence


def describe(path: str) -> str:
    """The listing as text (``ValueError`` for a file that is not MCAP)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            s = reader.get_summary()
            meta = [m.name for m in reader.iter_metadata()]
    except OSError:
        raise
    except Exception as exc:
        raise ValueError(f"{path}: not an MCAP file ({type(exc).__name__}: {exc})") from None
    if s is None or s.statistics is None:
        raise ValueError(f"{path}: no summary section (not finished?)")
    st = s.statistics
    lines = [
        f"{path}: {st.message_count} messages, {len(s.channels)} channels, {len(s.schemas)} schemas, "
        f"{(st.message_end_time - st.message_start_time) / 1e9:.3f} s",
        "schemas: " + ", ".join(sorted(f"{x.name} ({x.encoding})" for x in s.schemas.values())),
        "metadata: " + (", ".join(meta) or "none"),
    ]
    for cid, ch in sorted(s.channels.items(), key=lambda kv: kv[1].topic):
        lines.append(f"  {ch.topic}  {s.schemas[ch.schema_id].name}  {st.channel_message_counts.get(cid, 0)}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m guidance_service.recording FILE.mcap", file=sys.stderr)
        return 2
    try:
        print(describe(args[0]))
    except (OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
