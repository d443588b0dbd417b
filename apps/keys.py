"""``swarmgcs keys new FILE [--force]``: a fresh MAVLink-2 signing key.

Writes 32 random bytes (``os.urandom``), the raw form both ``swarmgcs vehicles --signing-key FILE``
and ``SigningConfig.from_key_file`` read, with permissions 0600 from the moment the file exists
(created under a temporary name in the same directory with mode 0600, then renamed into place,
so a reader never sees a half-written or world-readable key). An existing FILE is kept unless
``--force``. Exit 2 with one line on bad input.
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
