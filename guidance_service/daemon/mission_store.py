"""Mission progress that survives a restart of ``guidance-service`` (``mission.state_file``).

The file is one small JSON object, rewritten atomically (a temporary file in the same
directory, fsync, ``os.replace``) each time a target is reached or a mission is adopted::

    {"version": 1, "vessel_id": "cse1", "source": "config", "mission": "3f2a9c0d1b7e4a55",
     "index": 2, "targets": 4, "updated_unix_s": 1767000000.0}

``mission`` is the mission's signature: for a vessel mission the hash of its downloaded items
(:func:`guidance_service.mavlink.mission.mission_signature`), for a config mission the hash of
its target list (:func:`targets_signature`). ``index`` is the index of the first target not yet
reached (``targets`` = all reached). On start, :func:`resume_index` returns the stored index only
when vessel id, source, signature and target count all match - a changed mission starts from its
beginning (or, for a vessel mission, where the vessel's MISSION_CURRENT says). A missing,
unreadable or malformed file is not an error: the mission starts from the beginning and the
reason is reported.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

VERSION = 1


@dataclass(frozen=True, slots=True)
class Progress:
    """The stored progress of one mission."""

    vessel_id: str
    source: str
    mission: str
    index: int
    targets: int
    updated_unix_s: float = 0.0


def targets_signature(points: Sequence[tuple[float, float]]) -> str:
    """Signature of a config mission: SHA-256 of its targets rounded to 1 mm (16 hex chars)."""
    h = hashlib.sha256()
    for n, e in points:
        h.update(f"{round(n, 3):.3f},{round(e, 3):.3f};".encode())
    return h.hexdigest()[:16]


def load_progress(path: str | Path) -> tuple[Progress | None, str]:
    """``(progress, "")``, or ``(None, reason)`` when the file is absent or unusable."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, "no state file"
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return None, f"unreadable state file: {type(exc).__name__}: {exc}"
    if not isinstance(data, dict) or data.get("version") != VERSION:
        return None, "state file has another format"
    try:
        prog = Progress(
            str(data["vessel_id"]),
            str(data["source"]),
            str(data["mission"]),
            int(data["index"]),
            int(data["targets"]),
            float(data.get("updated_unix_s", 0.0)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        return None, f"state file is malformed: {type(exc).__name__}: {exc}"
    if not 0 <= prog.index <= prog.targets:
        return None, f"state file index {prog.index} not in [0, {prog.targets}]"
    return prog, ""


def save_progress(path: str | Path, progress: Progress) -> None:
    """Write ``progress`` atomically (``OSError`` on failure; the old file stays intact)."""
    p = Path(path)
    data = {
        "version": VERSION,
        "vessel_id": progress.vessel_id,
        "source": progress.source,
        "mission": progress.mission,
        "index": progress.index,
        "targets": progress.targets,
        "updated_unix_s": progress.updated_unix_s,
    }
    write_atomically(p, json.dumps(data) + "\n")


def write_atomically(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` so a crash leaves the old file or the new one, never a part:
    a temporary file in the same directory, fsync'd, renamed over ``path``, then the directory
    fsync'd (so the rename itself survives a power cut). ``OSError`` on failure."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    dfd = os.open(parent, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


def resume_index(
    progress: Progress | None, vessel_id: str, source: str, mission: str, n_targets: int
) -> int | None:
    """The index to resume at, or None when ``progress`` is for another mission."""
    if progress is None:
        return None
    if (progress.vessel_id, progress.source, progress.mission, progress.targets) != (
        vessel_id,
        source,
        mission,
        n_targets,
    ):
        return None
    return progress.index
