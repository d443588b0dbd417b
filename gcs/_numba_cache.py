"""Where numba caches the compiled kernels: a directory keyed by the kernels' own source.

Numba's ``cache=True`` invalidates a cached function only when *its own file* changes; a change
in a kernel it calls from another file is not seen (numba's "Notes on Caching", cache
limitations), so after editing ``gcs/swarm/_kernels/walls.py`` the fused tick kernel in
``gcs/loop/_tick_kernel.py`` would keep running the old wall code from its cache. We key the
cache directory by a hash of every ``gcs`` source file that defines a kernel: any kernel edit
gives a fresh directory, so no cached kernel ever runs code other than what is on disk.

A ``NUMBA_CACHE_DIR`` set by the user is left alone. Only the four most recently used cache
directories are kept.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

KEEP = 4


def _kernel_sources(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts and b"njit" in p.read_bytes())


def kernel_hash(root: Path | None = None) -> str:
    """sha256 (16 hex digits) over the relative path and bytes of every kernel source in gcs."""
    root = root or Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in _kernel_sources(root):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def configure() -> str | None:
    """Point NUMBA_CACHE_DIR at this source's directory (unless set); returns it, or None
    when the user's own setting stands or the cache root cannot be made."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "swarmgcs" / "numba"
    target = base / kernel_hash()
    try:
        target.mkdir(parents=True, exist_ok=True)
        os.utime(target)
        old = sorted((p for p in base.iterdir() if p.is_dir() and p != target), key=lambda p: p.stat().st_mtime, reverse=True)
        for stale in old[KEEP - 1:]:
            shutil.rmtree(stale, ignore_errors=True)
    except OSError:
        return None
    os.environ["NUMBA_CACHE_DIR"] = str(target)
    if "numba" in sys.modules:  # imported first by someone else: tell its config too
        from numba.core import config

        config.CACHE_DIR = str(target)
    return str(target)
