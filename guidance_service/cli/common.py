"""Command-line conventions shared by the link processes (``guidance-service``, ``sil-vessel``).

* Errors are **one line** on stderr, ``PROG: error: MESSAGE`` (whitespace collapsed), with exit
  status 2 for a bad flag or configuration (:class:`OneLineArgumentParser`, :func:`fail`).
* The link flags: ``--mavlink URL`` (one, or repeatable), ``--zenoh-listen ENDPOINT`` and
  ``--zenoh-connect ENDPOINT`` (repeatable) replace config keys (:func:`add_link_flags`,
  :func:`link_flag_keys`); :func:`flag_overrides` turns the flags given into dotted-key
  overrides, and :func:`describe_error` names the flag when a bad value came from one.
* :func:`load_signing_key` reads ``mavlink.signing_key_file`` as a configuration value: a bad
  file is a :class:`~guidance_service.params.schema.ParamError` naming the key.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from typing import Any, NoReturn

from guidance_service.params.schema import ParamError

#: the config key that ``mavlink.signing_key_file``-style errors are reported under
SIGNING_KEY_FILE_KEY = "mavlink.signing_key_file"


def error_line(prog: str, message: str) -> str:
    """``PROG: error: MESSAGE`` on one line (runs of whitespace, newlines included, become one space)."""
    return f"{prog}: error: {' '.join(str(message).split())}"


def fail(prog: str, message: str, status: int = 2) -> int:
    """Print :func:`error_line` to stderr; returns ``status`` (for ``return fail(...)`` in a main)."""
    print(error_line(prog, message), file=sys.stderr)
    return status


class OneLineArgumentParser(argparse.ArgumentParser):
    """``argparse`` whose usage errors are :func:`error_line` on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        raise SystemExit(fail(self.prog, message, 2))


def link_flag_keys(mavlink_key: str) -> dict[str, str]:
    """Link flag -> the config key it replaces (``--mavlink`` -> ``mavlink_key``, the Zenoh lists)."""
    return {"--mavlink": mavlink_key, "--zenoh-listen": "zenoh.listen", "--zenoh-connect": "zenoh.connect"}


def add_link_flags(p: argparse.ArgumentParser, mavlink_key: str, *, repeatable_mavlink: bool) -> None:
    """Add ``--mavlink URL`` (repeatable or not), ``--zenoh-listen`` and ``--zenoh-connect`` to ``p``."""
    if repeatable_mavlink:
        p.add_argument(
            "--mavlink",
            metavar="URL",
            action="append",
            help=f"pymavlink connection string (repeatable; replaces {mavlink_key})",
        )
    else:
        p.add_argument(
            "--mavlink", metavar="URL", help=f"pymavlink connection string (overrides {mavlink_key})"
        )
    p.add_argument(
        "--zenoh-listen", metavar="ENDPOINT", action="append", help="zenoh listen endpoint (repeatable)"
    )
    p.add_argument(
        "--zenoh-connect", metavar="ENDPOINT", action="append", help="zenoh connect endpoint (repeatable)"
    )


def flag_overrides(args: argparse.Namespace, flag_keys: Mapping[str, str]) -> dict[str, Any]:
    """Dotted config keys set by the flags of ``flag_keys`` that were given (lists copied).

    A flag counts as given when its value is not ``None`` and not an empty list (``--flag ""``
    is given, and left for the configuration to reject).
    """
    out: dict[str, Any] = {}
    for flag, key in flag_keys.items():
        value = getattr(args, flag.lstrip("-").replace("-", "_"))
        if value is None or (isinstance(value, list) and not value):
            continue
        out[key] = list(value) if isinstance(value, list) else value
    return out


def describe_error(
    err: ParamError,
    overrides: Mapping[str, Any],
    flag_keys: Mapping[str, str],
    *,
    fallback_flag: str | None = None,
) -> str:
    """The error text, prefixed with the flag when its key (or an item ``key[i]``) came from one.

    ``fallback_flag`` (e.g. ``--set``) prefixes an error whose key is another override.
    """
    text = str(err)
    for flag, key in flag_keys.items():
        if key in overrides and (err.key == key or err.key.startswith(key + "[")):
            return f"{flag} ({text})"
    if fallback_flag is not None and err.key in overrides:
        return f"{fallback_flag} ({text})"
    return text


def load_signing_key(path: str, key: str = SIGNING_KEY_FILE_KEY) -> bytes | None:
    """The 32-byte signing secret of ``path`` (``None`` for ``""``: signing off).

    An unreadable, missing or empty file raises :class:`ParamError` naming ``key``.
    """
    if not path:
        return None
    from guidance_service.mavlink.signing import read_signing_key

    try:
        return read_signing_key(path)
    except ValueError as exc:
        raise ParamError(key, str(exc)) from None
