"""The console's keymap file: binding ids remapped to other keys (docs/console.md, "Keys").

    # ~/.config/swarmgcs/keymap.toml (or --keymap FILE)
    [keys]
    vehicle-land = "x"          # Textual key names, comma separated
    fleet-arm = "f2"

Every id must be one of ``keymap.KEYS``; every key a name Textual knows; a letter is bound in both
cases (``x`` means ``x,X``: Caps Lock must not change what a key does); after the remap no key
may do two things on the same screen. Anything else is a ``KeymapError`` whose message is one
line naming the file, the key and what was expected (the CLI prints it and exits 2).
"""

from __future__ import annotations

import difflib
import os
import tomllib
import unicodedata
from collections.abc import Mapping
from pathlib import Path

from textual.keys import Keys, _character_to_key

from .keymap import KEYS

__all__ = ["KeymapError", "both_cases", "default_keymap_path", "load_keymap", "resolve_keymap", "validate_keymap"]

MODIFIERS = ("ctrl", "shift", "alt", "meta", "super", "hyper")
_NAMED = {k.value for k in Keys}


class KeymapError(ValueError):
    pass


def default_keymap_path(env: Mapping[str, str] | None = None) -> Path:
    """``$XDG_CONFIG_HOME/swarmgcs/keymap.toml``, else ``~/.config/swarmgcs/keymap.toml``."""
    env = os.environ if env is None else env
    base = env.get("XDG_CONFIG_HOME") or str(Path(env.get("HOME", "~")).expanduser() / ".config")
    return Path(base) / "swarmgcs" / "keymap.toml"


def _valid_key(key: str) -> bool:
    if len(key) == 1:
        return key.isprintable() and not key.isspace()
    *mods, base = key.split("+")
    if not base or any(m not in MODIFIERS for m in mods) or len(set(mods)) != len(mods):
        return False
    if len(base) == 1:
        return base.isprintable() and not base.isspace()
    if base in _NAMED:
        return True
    try:  # Textual names printable characters after their Unicode names: "question_mark"
        char = unicodedata.lookup(base.replace("_", " ").upper())
    except KeyError:
        return False
    return _character_to_key(char) == base


def _normalise(keys: str) -> list[str]:
    return [_character_to_key(k.strip()) if len(k.strip()) == 1 else k.strip() for k in keys.split(",")]


def both_cases(keys: str) -> str:
    """``x`` -> ``x,X`` (and ``X`` -> ``X,x``): a letter key means the letter in either case."""
    out = [k.strip() for k in keys.split(",")]
    for k in list(out):
        if len(k) == 1 and k.isascii() and k.isalpha() and k.swapcase() not in out:
            out.append(k.swapcase())
    return ",".join(out)


def validate_keymap(keymap: Mapping[str, object], where: str) -> dict[str, str]:
    """Check a ``[keys]`` table (see the module docstring); returns it as id -> keys."""
    by_id = {k.id: k for k in KEYS}
    out: dict[str, str] = {}
    for binding_id, value in keymap.items():
        if binding_id not in by_id:
            close = difflib.get_close_matches(binding_id, list(by_id), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise KeymapError(f"{where}: keys.{binding_id}: unknown binding id{hint}; expected one of the ids "
                              "in docs/console.md")
        if not isinstance(value, str) or not value.strip():
            raise KeymapError(f"{where}: keys.{binding_id}: expected a string of Textual key names such as "
                              f"\"ctrl+a\" or \"l,L\", got {value!r}")
        for key in _normalise(value):
            if not _valid_key(key):
                raise KeymapError(f"{where}: keys.{binding_id}: {key!r} is not a key name; expected e.g. \"l\", "
                                  "\"ctrl+a\", \"f2\", \"question_mark\"")
        out[binding_id] = both_cases(value)
    # no key may do two things at once: the main screen's and the app's keys share one context, the
    # fleet grid's (↑ ↓ escape while it has focus) are a context of their own that overrides it
    owner: dict[tuple[str, str], str] = {}
    for k in KEYS:
        context = "grid" if k.scope == "grid" else "main"
        for key in _normalise(out.get(k.id, k.keys)):
            other = owner.setdefault((context, key), k.id)
            if other != k.id:
                culprit, victim = (k.id, other) if k.id in out else (other, k.id)
                raise KeymapError(f"{where}: keys.{culprit}: {key!r} is also bound to {victim}; expected each key "
                                  "to do one thing")
    return out


def load_keymap(path: Path) -> dict[str, str]:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise KeymapError(f"{path}: no such keymap file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise KeymapError(f"{path}: cannot read it: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise KeymapError(f"{path}: not valid TOML: {exc}") from None
    for key in data:
        if key != "keys":
            raise KeymapError(f"{path}: {key}: unknown; expected only a [keys] table of binding id = \"keys\"")
    table = data.get("keys", {})
    if not isinstance(table, dict):
        raise KeymapError(f"{path}: keys: expected a table ([keys]) of binding id = \"keys\"")
    return validate_keymap(table, str(path))


def resolve_keymap(path: Path | None, env: Mapping[str, str] | None = None) -> tuple[dict[str, str], Path | None]:
    """``--keymap FILE`` (must exist), else the default location if a file is there, else none."""
    if path is not None:
        return load_keymap(path), path
    default = default_keymap_path(env)
    if default.is_file():
        return load_keymap(default), default
    return {}, None
