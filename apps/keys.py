"""``swarmgcs keys new FILE [--force]``: a fresh MAVLink-2 signing key;
``swarmgcs keys push NEWFILE [--key FILE] [--target all|1-4,7]``: set it on the vehicles.

``new`` writes 32 random bytes (``os.urandom``), the raw form both ``swarmgcs vehicles --signing-key FILE``
and ``SigningConfig.from_key_file`` read, with permissions 0600 from the moment the file exists
(created under a temporary name in the same directory with mode 0600, then renamed into place,
so a reader never sees a half-written or world-readable key). An existing FILE is kept unless
``--force``. Exit 2 with one line on bad input.

``push`` listens on PX4's API ports (``--port-offset``, ``--host``) with the current key
(``--key FILE``; without it the vehicles have no key yet and SETUP_SIGNING goes unsigned), sends
SETUP_SIGNING with the key in NEWFILE to every vehicle of ``--target``, then listens with the new
key and prints one line per target: ``sysid N: new key`` when its own frames verify under the new
key, else ``sysid N: not confirmed`` (armed vehicles refuse SETUP_SIGNING, as PX4 does). Exit 0
when every target confirmed, 1 when one did not, 2 on bad input (gcs/link/keypush.py).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

KEY_BYTES = 32


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="keys_command", metavar="ACTION")
    sub.required = True
    new = sub.add_parser("new", help="write a new 32-byte signing key (mode 0600)")
    new.add_argument("file", type=Path, help="where to write the key")
    new.add_argument("--force", action="store_true", help="replace an existing file")
    push = sub.add_parser("push", help="set a new signing key on vehicles (SETUP_SIGNING over the signed link)")
    push.add_argument("file", type=Path, help="the new key (32 raw bytes or 64 hex digits)")
    push.add_argument("--key", type=Path, default=None, metavar="FILE",
                      help="the key the vehicles have now (default: none, they are not signing yet)")
    push.add_argument("--target", default="all", help="all (every vehicle heard) or sysids like 1-4,7")
    push.add_argument("--expect", type=int, default=None, metavar="N",
                      help="stop listening for vehicles once N are heard (default: listen --hear-s)")
    push.add_argument("--hear-s", type=float, default=5.0, help="how long to listen for the vehicles (s)")
    push.add_argument("--confirm-s", type=float, default=10.0, help="how long to wait for the new key (s)")
    push.add_argument("--host", default="0.0.0.0", help="address to listen on")
    push.add_argument("--port-offset", type=int, default=0, help="add this to every MAVLink port (tests)")


def write_key(path: Path, *, force: bool = False) -> bytes:
    """Write a new key to ``path`` atomically with mode 0600; returns it. FileExistsError if
    ``path`` exists and not ``force``."""
    path = Path(path)
    if path.exists() and not force:
        raise FileExistsError(f"{path}: exists (use --force to replace it)")
    if path.exists() and not path.is_file():
        raise IsADirectoryError(f"{path}: not a regular file")
    key = os.urandom(KEY_BYTES)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        os.fchmod(fd, 0o600)  # whatever the umask
        with os.fdopen(fd, "wb") as fh:
            fh.write(key)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return key


def run(args: argparse.Namespace) -> int:
    if args.keys_command == "push":
        return _push(args)
    path: Path = args.file
    try:
        write_key(path, force=args.force)
    except FileExistsError as exc:
        print(f"swarmgcs keys: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"swarmgcs keys: {path}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"wrote a {KEY_BYTES}-byte signing key to {path} (mode 0600)")
    return 0


def _push(args: argparse.Namespace) -> int:
    import asyncio

    from gcs.link import LinkConfig, SigningConfig
    from gcs.link.keypush import push_key
    from gcs.targets import TargetError

    try:
        new_key = SigningConfig.from_key_file(args.file).secret_key
        current = SigningConfig.from_key_file(args.key) if args.key is not None else None
    except OSError as exc:
        print(f"swarmgcs keys push: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"swarmgcs keys push: {exc}", file=sys.stderr)
        return 2
    if args.hear_s <= 0 or args.confirm_s <= 0:
        print("swarmgcs keys push: --hear-s and --confirm-s must be > 0", file=sys.stderr)
        return 2
    config = LinkConfig(host=args.host, port_offset=args.port_offset)
    try:
        result = asyncio.run(push_key(config, new_key, current=current, target=args.target, expect=args.expect,
                                      hear_s=args.hear_s, confirm_s=args.confirm_s))
    except TargetError as exc:
        print(f"swarmgcs keys push: --target: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"swarmgcs keys push: {exc}", file=sys.stderr)
        return 2
    for sysid in result.targets:
        print(f"sysid {sysid}: " + ("new key" if sysid in result.confirmed else "not confirmed"))
    print(f"{len(result.confirmed)}/{len(result.targets)} vehicles on the new key (heard {len(result.heard)})")
    return 0 if result.ok else 1
