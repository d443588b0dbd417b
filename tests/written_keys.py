"""What a scenario file sets, and whether a loaded scenario carries it as written: shared by the
tests that load shipped and mutated files (tests/unit/test_scenario_config.py,
tests/hostile/test_bad_files.py)."""

from __future__ import annotations

import tomllib

__all__ = ["same_value", "written_keys"]


def written_keys(text: str) -> dict[str, object]:
    """The scenario keys a file sets itself (``section.key``), as TOML reads them."""
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return {}
    return {f"{section}.{key}": value for section, body in table.items() if isinstance(body, dict)
            for key, value in body.items()}


def same_value(loaded: object, written: object) -> bool:
    if isinstance(written, bool) or isinstance(loaded, bool):
        return loaded is written
    if isinstance(written, (int, float)) and isinstance(loaded, (int, float)):
        return float(loaded) == float(written)
    if isinstance(written, (int, float)) and isinstance(loaded, (list, tuple)):  # K = 2: the diagonal 2, 2, 2
        return all(same_value(x, written) for x in loaded)
    if isinstance(written, list) and isinstance(loaded, (list, tuple)):
        return len(loaded) == len(written) and all(same_value(a, b) for a, b in zip(loaded, written, strict=True))
    if isinstance(written, dict) and isinstance(loaded, dict):  # a wall: what was written, defaults beside it
        return all(k in loaded and same_value(loaded[k], v) for k, v in written.items())
    return loaded == written
