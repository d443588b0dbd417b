"""Logging for every swarmgcs process: one set-up, inherited by the child processes.

``swarmgcs --log-level LEVEL`` (default ``warning``) sets what reaches stderr. A run that has a
directory (``swarmgcs run``, the console, ``--backend sitl``) also writes ``swarmgcs.log`` there,
beside ``tlogs/``, at ``info`` or finer, from every process of the run: the parent sets
``SWARMGCS_LOG_LEVEL`` and ``SWARMGCS_LOG_FILE`` in its environment, and each child (the
vehicles process, its workers, the console's loop process, sweep workers) calls
``setup_from_env()`` first and appends to the same file. Each line names its process, pid and
logger. Third-party loggers (asyncio, aiohttp, numba, matplotlib, distributed, textual) are
kept at warning whatever the level.

Module loggers are ``logging.getLogger(__name__)``; user-facing CLI output stays ``print``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from collections.abc import Iterator
from pathlib import Path

__all__ = ["ENV_FILE", "ENV_LEVEL", "LEVELS", "LOG_NAME", "parse_level", "run_log", "setup", "setup_from_env"]

ENV_LEVEL = "SWARMGCS_LOG_LEVEL"
ENV_FILE = "SWARMGCS_LOG_FILE"
LOG_NAME = "swarmgcs.log"
LEVELS = ("debug", "info", "warning", "error", "critical")
FORMAT = "%(asctime)s %(levelname)-7s %(processName)s[%(process)d] %(name)s: %(message)s"
THIRD_PARTY = ("asyncio", "aiohttp", "numba", "matplotlib", "distributed", "dask", "textual", "PIL",
               "fsspec", "tornado", "bokeh", "urllib3", "markdown_it")
FILE_LEVEL = logging.INFO  # a run's log file holds at least info, whatever reaches stderr

_STDERR_HANDLER = "swarmgcs-stderr"
_FILE_HANDLER = "swarmgcs-file"


class _CurrentStderr(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is at the time (a test's capture, a redirected child)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property
    def stream(self):  # type: ignore[override]
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


def parse_level(text: str) -> int:
    """``"info"`` -> ``logging.INFO``; raises ``ValueError`` naming the levels."""
    if text.lower() not in LEVELS:
        raise ValueError(f"--log-level: expected one of {', '.join(LEVELS)}, got {text!r}")
    return getattr(logging, text.upper())


def _handler(name: str) -> logging.Handler | None:
    return next((h for h in logging.getLogger().handlers if h.get_name() == name), None)


def _apply_levels() -> None:
    root = logging.getLogger()
    levels = [h.level for h in root.handlers if h.get_name() in (_STDERR_HANDLER, _FILE_HANDLER)]
    root.setLevel(min(levels, default=logging.WARNING))
    for name in THIRD_PARTY:
        logging.getLogger(name).setLevel(logging.WARNING)


def _add_file(path: Path, level: int) -> logging.Handler:
    old = _handler(_FILE_HANDLER)
    if old is not None:
        logging.getLogger().removeHandler(old)
        old.close()
    handler = logging.FileHandler(path, mode="a", encoding="utf-8", delay=False)
    handler.set_name(_FILE_HANDLER)
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter(FORMAT))
    logging.getLogger().addHandler(handler)
    return handler


def setup(level: str | None = None, *, stderr: bool = True) -> int:
    """Configure this process: stderr at ``level`` (else ``$SWARMGCS_LOG_LEVEL``, else warning),
    plus ``$SWARMGCS_LOG_FILE`` when a parent set it. Exports the level for child processes.
    Returns the numeric level."""
    text = level or os.environ.get(ENV_LEVEL) or "warning"
    try:
        numeric = parse_level(text)
    except ValueError:
        numeric, text = logging.WARNING, "warning"  # a bad inherited value must not kill a child
    os.environ[ENV_LEVEL] = text.lower()
    root = logging.getLogger()
    old = _handler(_STDERR_HANDLER)
    if old is not None:
        root.removeHandler(old)
    if stderr:
        handler = _CurrentStderr()
        handler.set_name(_STDERR_HANDLER)
        handler.setLevel(numeric)
        handler.setFormatter(logging.Formatter(FORMAT))
        root.addHandler(handler)
    log_file = os.environ.get(ENV_FILE)
    if log_file:
        with contextlib.suppress(OSError):  # the run directory may be gone; stderr still works
            _add_file(Path(log_file), min(numeric, FILE_LEVEL))
    _apply_levels()
    logging.captureWarnings(True)
    return numeric


def setup_from_env() -> None:
    """For a child process: the parent's level and run log file (stderr stays the parent's)."""
    setup(None, stderr=True)


@contextlib.contextmanager
def run_log(run_dir: Path, *, stderr: bool = True) -> Iterator[Path]:
    """Log to ``run_dir/swarmgcs.log`` (and tell child processes started meanwhile to do so);
    ``stderr=False`` silences the stderr handler meanwhile (a full-screen console owns the
    terminal). Restores the previous state on exit."""
    path = Path(run_dir) / LOG_NAME
    numeric = parse_level(os.environ.get(ENV_LEVEL) or "warning")
    previous_file = os.environ.get(ENV_FILE)
    stderr_handler = _handler(_STDERR_HANDLER)
    saved_level = stderr_handler.level if stderr_handler is not None else None
    if stderr_handler is not None and not stderr:
        stderr_handler.setLevel(logging.CRITICAL + 1)
    handler = _add_file(path, min(numeric, FILE_LEVEL))
    os.environ[ENV_FILE] = str(path)
    _apply_levels()
    try:
        yield path
    finally:
        logging.getLogger().removeHandler(handler)
        handler.close()
        if previous_file is None:
            os.environ.pop(ENV_FILE, None)
        else:
            os.environ[ENV_FILE] = previous_file
        if stderr_handler is not None and saved_level is not None:
            stderr_handler.setLevel(saved_level)
        _apply_levels()
