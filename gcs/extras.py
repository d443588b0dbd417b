"""Optional stacks are extras of the package (pyproject.toml); a command that needs a missing
one says which, in one line, and exits 2:

    swarmgcs sweep: needs the [cluster] extra: pip install 'swarmgcs[cluster]'

``apps.cli`` turns a ``ModuleNotFoundError`` of one of these modules into that line, so a
subcommand only has to import its stack lazily (inside the function that needs it).
"""

from __future__ import annotations

import importlib.util

__all__ = ["EXTRA_OF_MODULE", "MissingExtra", "extra_hint", "missing_extra", "require"]

# top-level module -> the extra that installs it
EXTRA_OF_MODULE: dict[str, str] = {
    "openvr": "vr",
    "evdev": "gamepad",
    "dask": "cluster",
    "distributed": "cluster",
    "matplotlib": "plots",
    "mavsdk": "dev",
    "playwright": "dev",
    "scipy": "dev",
}


class MissingExtra(RuntimeError):
    """An optional stack is not installed; ``str(err)`` is the one line to show."""


def extra_hint(extra: str) -> str:
    return f"needs the [{extra}] extra: pip install 'swarmgcs[{extra}]'"


def missing_extra(exc: BaseException) -> str | None:
    """The one-line hint when ``exc`` is an import failure of an extra's module, else None."""
    if isinstance(exc, MissingExtra):
        return str(exc)
    if isinstance(exc, ModuleNotFoundError) and exc.name:
        extra = EXTRA_OF_MODULE.get(exc.name.partition(".")[0])
        if extra is not None:
            return extra_hint(extra)
    return None


def require(module: str) -> None:
    """Raise ``MissingExtra`` now (before any work) when ``module``'s extra is not installed."""
    if importlib.util.find_spec(module) is None:
        raise MissingExtra(extra_hint(EXTRA_OF_MODULE[module.partition(".")[0]]))
