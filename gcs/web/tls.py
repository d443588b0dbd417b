"""HTTPS/WSS for the 3-D view: WebXR needs a secure context, and a headset on the LAN reaches
the view by an address that is not localhost, where only HTTPS is one.

``swarmgcs view --tls`` (and ``console --web --tls``) uses a self-signed certificate that it
creates once and keeps under ``$XDG_DATA_HOME/swarmgcs/tls/`` (``~/.local/share/swarmgcs/tls/``),
so the headset's browser is told to trust it once; ``--cert``/``--key`` use your own instead.
The SHA-256 fingerprint is printed so that the one shown by the headset's browser can be
checked against it (docs/web.md).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import hashlib
import ipaddress
import os
import socket
import ssl
from dataclasses import dataclass
from pathlib import Path

__all__ = ["TlsError", "TlsFiles", "add_tls_arguments", "default_dir", "ensure_self_signed", "fingerprint_sha256",
           "resolve_tls", "server_context", "spki_sha256_b64", "tls_files_from_args", "tls_from_args"]

CERT_NAME, KEY_NAME = "cert.pem", "key.pem"
VALID_DAYS = 397  # what browsers accept for a leaf certificate; renewed when 7 days are left
RENEW_BEFORE = dt.timedelta(days=7)


class TlsError(ValueError):
    """A certificate or key cannot be used; ``str(err)`` is the one line to show."""


@dataclass(frozen=True)
class TlsFiles:
    cert: Path
    key: Path
    created: bool = False  # made just now (a new fingerprint to trust)

    @property
    def fingerprint(self) -> str:
        return fingerprint_sha256(self.cert)


def default_dir() -> Path:
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "swarmgcs" / "tls"


def _load_cert(path: Path):  # -> x509.Certificate
    from cryptography import x509

    try:
        return x509.load_pem_x509_certificate(path.read_bytes())
    except FileNotFoundError:
        raise TlsError(f"{path}: certificate file not found") from None
    except (OSError, ValueError) as exc:
        raise TlsError(f"{path}: not a PEM certificate ({exc})") from None


def fingerprint_sha256(cert_path: Path) -> str:
    """``AB:CD:...``: SHA-256 over the DER certificate, as browsers show it."""
    from cryptography.hazmat.primitives import hashes

    digest = _load_cert(Path(cert_path)).fingerprint(hashes.SHA256())
    return ":".join(f"{b:02X}" for b in digest)


def spki_sha256_b64(cert_path: Path) -> str:
    """Base64 SHA-256 of the public key (what Chromium's --ignore-certificate-errors-spki-list takes)."""
    import base64

    from cryptography.hazmat.primitives import serialization

    der = _load_cert(Path(cert_path)).public_key().public_bytes(serialization.Encoding.DER,
                                                                serialization.PublicFormat.SubjectPublicKeyInfo)
    return base64.b64encode(hashlib.sha256(der).digest()).decode()


def _local_names() -> tuple[list[str], list[ipaddress.IPv4Address | ipaddress.IPv6Address]]:
    names = ["localhost"]
    with contextlib.suppress(OSError):
        names.append(socket.gethostname())
    ips: list[ipaddress.IPv4Address | ipaddress.IPv6Address] = [ipaddress.ip_address("127.0.0.1"),
                                                                 ipaddress.ip_address("::1")]
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.connect(("192.0.2.1", 9))  # TEST-NET-1: picks the outgoing interface, sends nothing
        ips.append(ipaddress.ip_address(s.getsockname()[0]))
    return sorted(set(names)), list(dict.fromkeys(ips))


def _still_good(cert_path: Path, key_path: Path) -> bool:
    try:
        cert = _load_cert(cert_path)
    except TlsError:
        return False
    return key_path.is_file() and cert.not_valid_after_utc - dt.datetime.now(dt.UTC) > RENEW_BEFORE


def ensure_self_signed(directory: Path | None = None) -> TlsFiles:
    """The kept self-signed certificate in ``directory`` (default ``default_dir()``), made now if
    missing or about to expire: ECDSA P-256, for localhost, this host's name and its LAN address."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    folder = Path(directory) if directory is not None else default_dir()
    cert_path, key_path = folder / CERT_NAME, folder / KEY_NAME
    if _still_good(cert_path, key_path):
        return TlsFiles(cert_path, key_path)
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError as exc:
        raise TlsError(f"{folder}: cannot create the certificate folder ({exc.strerror})") from None
    key = ec.generate_private_key(ec.SECP256R1())
    names, ips = _local_names()
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "swarmgcs view"),
                         x509.NameAttribute(NameOID.ORGANIZATION_NAME, "swarmgcs (self-signed)")])
    now = dt.datetime.now(dt.UTC)
    cert = (x509.CertificateBuilder().subject_name(subject).issuer_name(subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=VALID_DAYS))
            .add_extension(x509.SubjectAlternativeName([*map(x509.DNSName, names), *map(x509.IPAddress, ips)]),
                           critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
            .sign(key, hashes.SHA256()))
    key_pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                serialization.NoEncryption())
    for path, data, mode in ((key_path, key_pem, 0o600), (cert_path, cert.public_bytes(serialization.Encoding.PEM), 0o644)):
        tmp = path.with_name(path.name + ".part")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)  # never half-written
    return TlsFiles(cert_path, key_path, created=True)


def server_context(files: TlsFiles) -> ssl.SSLContext:
    """A TLS server context for aiohttp; ``TlsError`` (one line) when the pair cannot be used."""
    ctx = ssl.create_default_context(ssl.Purpose.CLIENT_AUTH)
    ctx.minimum_version = ssl.TLSVersion.TLSv1_2
    try:
        ctx.load_cert_chain(files.cert, files.key)
    except FileNotFoundError as exc:
        raise TlsError(f"{exc.filename}: file not found") from None
    except (ssl.SSLError, OSError) as exc:
        raise TlsError(f"{files.cert}, {files.key}: not a usable certificate and key ({exc})") from None
    return ctx


def resolve_tls(tls: bool, cert: Path | None, key: Path | None, directory: Path | None = None) -> TlsFiles | None:
    """What ``--tls``/``--cert``/``--key`` ask for: None (plain HTTP), the given pair, or the kept
    self-signed one. ``--cert`` and ``--key`` go together and imply ``--tls``."""
    if (cert is None) != (key is None):
        raise TlsError("--cert and --key go together (a PEM certificate and its private key)")
    if cert is not None and key is not None:
        files = TlsFiles(Path(cert), Path(key))
        fingerprint_sha256(files.cert)  # readable and PEM, or one line now
        return files
    return ensure_self_signed(directory) if tls else None


def add_tls_arguments(parser, *, prefix: str = "") -> None:  # parser: argparse.ArgumentParser
    """``--tls``, ``--cert``, ``--key`` (``prefix="web-"`` gives ``--web-cert`` etc.; ``--tls`` stays)."""
    parser.add_argument("--tls", action="store_true",
                        help="serve HTTPS/WSS (WebXR on a headset needs it) with the kept self-signed certificate "
                             f"({default_dir()}) unless --{prefix}cert/--{prefix}key give one")
    parser.add_argument(f"--{prefix}cert", dest="tls_cert", type=Path, default=None, metavar="PEM",
                        help="TLS certificate (PEM) to serve with; implies --tls")
    parser.add_argument(f"--{prefix}key", dest="tls_key", type=Path, default=None, metavar="PEM",
                        help="its private key (PEM)")


def tls_files_from_args(args, print_to=None) -> TlsFiles | None:
    """The certificate ``--tls``/``--cert``/``--key`` ask for; prints where it is and its
    fingerprint through ``print_to``. Raises ``TlsError`` (one line)."""
    files = resolve_tls(args.tls, args.tls_cert, args.tls_key)
    if files is not None and print_to is not None:
        made = "new self-signed certificate" if files.created else "certificate"
        print_to(f"TLS {made} {files.cert}")
        print_to(f"TLS certificate SHA-256 fingerprint {files.fingerprint}")
    return files


def tls_from_args(args, print_to=None) -> ssl.SSLContext | None:
    files = tls_files_from_args(args, print_to)
    return server_context(files) if files is not None else None
