"""The scenarios shipped with swarmgcs, by name: ``swarmgcs run canyon`` as well as by path.

A scenario argument is a path when it names an existing file, or has a folder or a suffix
in it (``./x.toml``, ``runs/a.toml``); otherwise it is the name of a shipped scenario
(``canyon``, ``milling``, ...), looked up inside the installed ``scenarios`` package.
"""

from __future__ import annotations

from pathlib import Path

from gcs.resources import data_path

__all__ = ["resolve_scenario", "shipped_names", "shipped_path"]


def shipped_names() -> list[str]:
    return sorted(p.stem for p in data_path("scenarios").glob("*.toml"))


def shipped_path(name: str) -> Path:
    return data_path("scenarios", f"{name}.toml")


def resolve_scenario(arg: str | Path) -> Path:
    """The file a scenario argument means; raises ``ValueError`` (one line listing the shipped
    names) for a bare name that is neither a file nor a shipped scenario."""
    path = Path(arg)
    text = str(arg)
    if path.exists() or "/" in text or path.suffix or not text:
        return path
    if text in shipped_names():
        return shipped_path(text)
    raise ValueError(f"{text}: neither a scenario file nor a shipped scenario (shipped: {', '.join(shipped_names())})")
