"""The alpha = 0 twin of a run: the same scenario and seed flown without influence, run once
and kept in a cache keyed by what it depends on.

``twin_overrides`` turns a run's overrides into its twin's (alpha 0: an operator at alpha = 0
changes nothing the swarm does, and the swarm's random draws do not depend on it, so one twin
serves every operator and every influence setting of a seed; its key leaves them out). ``twin_key`` hashes
the twin's resolved scenario values, the backend and model, the package version and the source
of every package the run executes (``code_hash``), so a twin is never reused across a code
change. ``ensure_twin`` runs it when the cache lacks it; ``retention_for`` compares a finished
run with it (``gcs.loop.retention``).
"""

from __future__ import annotations

import hashlib
import importlib.resources
import json
import logging
import os
import tempfile
from collections.abc import Callable, Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

from gcs.loop.retention import RunArrays, load_arrays, retention, save_arrays

__all__ = ["TWIN_PACKAGES", "code_hash", "default_cache_dir", "ensure_twin", "kinematic_with_twin", "retention_for",
           "twin_key", "twin_overrides", "wants_twin", "write_kinematic_twin"]

log = logging.getLogger(__name__)

# the packages whose source decides what a run computes
TWIN_PACKAGES = ("gcs", "scenarios", "vr_input", "vehicles", "px4_contract")


@lru_cache(maxsize=1)
def code_hash() -> str:
    """sha256 over the path and bytes of every ``.py`` file of TWIN_PACKAGES (and the shipped
    scenario files), in sorted order: changes whenever the code a run executes changes."""
    h = hashlib.sha256()
    for pkg in TWIN_PACKAGES:
        root = importlib.resources.files(pkg)
        stack = [(root, pkg)]
        items: list[tuple[str, bytes]] = []
        while stack:
            node, rel = stack.pop()
            for child in node.iterdir():
                name = f"{rel}/{child.name}"
                if child.is_dir():
                    if child.name != "__pycache__" and not child.name.startswith("."):
                        stack.append((child, name))
                elif child.name.endswith((".py", ".toml")):
                    items.append((name, child.read_bytes()))
        for name, data in sorted(items):
            h.update(name.encode())
            h.update(b"\0")
            h.update(data)
    return h.hexdigest()


def package_version() -> str:
    import importlib.metadata

    try:
        return importlib.metadata.version("swarmgcs")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def default_cache_dir() -> Path:
    """``$SWARMGCS_TWIN_CACHE``, else ``$XDG_CACHE_HOME/swarmgcs/twins`` (~/.cache/...)."""
    env = os.environ.get("SWARMGCS_TWIN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "swarmgcs" / "twins"


def twin_overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """The run's overrides with alpha = 0 (the operator stays: at alpha = 0 it changes nothing
    the swarm does, and it draws none of the swarm's random numbers)."""
    return {**overrides, "influence.alpha": 0.0}


def twin_key(resolved_values: Mapping[str, Any], backend: str) -> str:
    """sha256 of the twin's resolved values (influence and operator keys left out: they change
    nothing at alpha = 0), the backend, the package version and ``code_hash()``."""
    relevant = {k: v for k, v in resolved_values.items() if not k.startswith(("influence.", "operator."))}
    blob = json.dumps({"values": relevant, "backend": backend, "version": package_version(), "code": code_hash()},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def ensure_twin(scenario_path: str | Path, overrides: Mapping[str, Any], backend: str,
                run: Callable[[str | Path, Path, dict[str, Any]], Any], cache_dir: Path | None = None
                ) -> tuple[RunArrays, dict[str, Any], Path]:
    """(twin arrays, twin metrics, its cache directory): from the cache, or by ``run(scenario,
    out_dir, twin_overrides)`` (which must write ``metrics.json`` and ``retention.npz``)."""
    from scenarios.config import load_scenario

    over = twin_overrides(overrides)
    scenario = load_scenario(scenario_path, over)
    key = twin_key(scenario.values, backend)
    cache = (cache_dir or default_cache_dir()) / key
    arrays_path, metrics_path = cache / "retention.npz", cache / "metrics.json"
    if not (arrays_path.exists() and metrics_path.exists()):
        log.info("twin %s: running %s (seed %s, %s)", key, scenario.name, scenario.seed, backend)
        cache.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cache.parent, prefix=f".{key}.") as tmp:
            out = Path(tmp) / "run"
            run(scenario_path, out, over)
            try:
                os.replace(out, cache)  # atomic: a cache entry is whole or absent
            except OSError:  # another process made it meanwhile: keep theirs
                if not (arrays_path.exists() and metrics_path.exists()):
                    raise
    return load_arrays(arrays_path), json.loads(metrics_path.read_text(encoding="utf-8")), cache


def write_kinematic_twin(scenario_path: str | Path, out_dir: Path, overrides: dict[str, Any]) -> None:
    """``ensure_twin``'s runner for the kinematic backend: the twin's metrics.json and
    retention.npz, nothing else."""
    from gcs.loop.retention import run_arrays
    from scenarios.config import load_scenario
    from scenarios.kinematic import run_kinematic
    from scenarios.output import write_json

    result = run_kinematic(load_scenario(scenario_path, overrides))
    out_dir.mkdir(parents=True)
    write_json(out_dir / "metrics.json", result.metrics)
    save_arrays(out_dir / "retention.npz", run_arrays(result.recorder))


def wants_twin(scenario: Any) -> bool:
    """A run has a twin when it has an operator and a gain: something to compare."""
    return scenario.operator.get("kind", "none") != "none" and scenario.tuning.alpha > 0.0


def kinematic_with_twin(scenario_path: str | Path, overrides: dict[str, Any], cache_dir: Path | None = None,
                        progress: Callable[[float], None] | None = None, record_path: Path | None = None):
    """A kinematic run and its retention against the twin: (KinematicResult, arrays, the
    retention figures or None when the run has no twin)."""
    from gcs.loop.retention import run_arrays
    from scenarios.config import load_scenario
    from scenarios.kinematic import run_kinematic

    scenario = load_scenario(scenario_path, overrides)
    result = run_kinematic(scenario, progress=progress, record_path=record_path)
    arrays = run_arrays(result.recorder)
    ret = None
    if wants_twin(scenario):
        twin, twin_metrics, where = ensure_twin(scenario_path, overrides, "kinematic", write_kinematic_twin, cache_dir)
        ret = retention_for(arrays, twin, twin_metrics, where)
    return result, arrays, ret


def retention_for(arrays: RunArrays, twin: RunArrays, twin_metrics: Mapping[str, Any], key_dir: Path) -> dict[str, Any]:
    """The retention figures of a run against its twin, plus what the twin did alone."""
    out = retention(arrays, twin)
    out["twin_cache"] = key_dir.name
    out["twin_m_group_mean"] = twin_metrics.get("m_group_mean")
    out["twin_traversed_at_s"] = twin_metrics.get("traversed_at_s")
    return out
