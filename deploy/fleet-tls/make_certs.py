#!/usr/bin/env python3
"""Make a private CA and one certificate per fleet identity for the secured Zenoh bus.

    python deploy/fleet-tls/make_certs.py OUT_DIR [--host NAME_OR_IP]... [--days N]
                                          [--identity CN]...

Writes ``ca.pem``/``ca.key`` and, for each identity, ``<CN>.pem``/``<CN>.key`` (PEM, ECDSA P-256,
keys mode 0600). The certificate's common name (CN) is the identity the router's access-control
subjects name (``cert_common_names``); every certificate is valid for both TLS server and client
use and names the ``--host`` values (default ``localhost`` and ``127.0.0.1``) so a client
connecting to the router's address can verify it (``tls.verify_name_on_connect``). Existing
files are not overwritten (exit 1) unless ``--force``. Keep ``ca.key`` offline: only the
``ca.pem`` and each node's own pair are installed on a node. Needs the ``cryptography`` package.
"""

from __future__ import annotations

import argparse
import datetime
import ipaddress
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

#: the identities of deploy/fleet-tls (router.toml's access-control subjects)
FLEET_IDENTITIES = ("seaguide-router", "seaguide-daemon-cse1", "seaguide-dashboard", "seaguide-ais")
DEFAULT_HOSTS = ("localhost", "127.0.0.1")


def _write_key(key: ec.EllipticCurvePrivateKey, path: Path) -> None:
    data = key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    os.chmod(path, 0o600)


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _validity(days: float) -> tuple[datetime.datetime, datetime.datetime]:
    now = datetime.datetime.now(datetime.UTC)
    return now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)


def make_ca(out: Path, cn: str = "seaguide-fleet-ca", days: float = 365.0, stem: str = "ca"):
    """A self-signed CA: writes ``<stem>.pem`` and ``<stem>.key``; returns (key, certificate)."""
    key = ec.generate_private_key(ec.SECP256R1())
    start, end = _validity(days)
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(cn))
        .issuer_name(_name(cn))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                key_cert_sign=True,
                crl_sign=True,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    _write_key(key, out / f"{stem}.key")
    (out / f"{stem}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return key, cert


def make_identity(
    out: Path, cn: str, ca_key, ca_cert, hosts: Sequence[str] = DEFAULT_HOSTS, days: float = 365.0
) -> None:
    """A certificate for ``cn`` signed by the CA (server and client use, SANs ``hosts``): writes
    ``<cn>.pem`` and ``<cn>.key``."""
    key = ec.generate_private_key(ec.SECP256R1())
    start, end = _validity(days)
    sans: list[x509.GeneralName] = []
    for h in hosts:
        try:
            sans.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            sans.append(x509.DNSName(h))
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(cn))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName(sans), critical=False)
        .add_extension(
            x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
            critical=False,
        )
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False
        )
        .sign(ca_key, hashes.SHA256())
    )
    _write_key(key, out / f"{cn}.key")
    (out / f"{cn}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def make_fleet(
    out: Path,
    identities: Sequence[str] = FLEET_IDENTITIES,
    hosts: Sequence[str] = DEFAULT_HOSTS,
    days: float = 365.0,
    force: bool = False,
) -> list[Path]:
    """The CA and one certificate per identity in ``out`` (created mode 0700); returns the files.
    ``FileExistsError`` if a file exists and not ``force``."""
    out.mkdir(parents=True, exist_ok=True, mode=0o700)
    files = [out / f"{stem}.{ext}" for stem in ("ca", *identities) for ext in ("pem", "key")]
    existing = [f for f in files if f.exists()]
    if existing and not force:
        raise FileExistsError(f"{existing[0]} exists (use --force to replace the fleet's certificates)")
    ca_key, ca_cert = make_ca(out, days=days)
    for cn in identities:
        make_identity(out, cn, ca_key, ca_cert, hosts, days)
    return files


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("out", type=Path, help="output directory")
    p.add_argument(
        "--identity", action="append", help=f"common name (default: {', '.join(FLEET_IDENTITIES)})"
    )
    p.add_argument("--host", action="append", help="DNS name or IP in every certificate (repeatable)")
    p.add_argument("--days", type=float, default=365.0, help="validity (days, default 365)")
    p.add_argument("--force", action="store_true", help="replace existing files")
    args = p.parse_args(argv)
    try:
        files = make_fleet(
            args.out, args.identity or FLEET_IDENTITIES, args.host or DEFAULT_HOSTS, args.days, args.force
        )
    except (FileExistsError, OSError, ValueError) as exc:
        print(f"make_certs: {exc}", file=sys.stderr)
        return 1
    print("\n".join(str(f) for f in files))
    return 0


if __name__ == "__main__":
    sys.exit(main())
