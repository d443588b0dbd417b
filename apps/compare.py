"""``swarmgcs compare RUN_A RUN_B``: the two runs' metrics side by side."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_a", type=Path)
    parser.add_argument("run_b", type=Path)


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list) and len(value) > 6:
        return f"[{len(value)} values]"
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_fmt(v)}" for k, v in value.items()) + "}"
    return "—" if value is None else str(value)


def compare_table(a: dict[str, Any], b: dict[str, Any], name_a: str, name_b: str) -> str:
    keys = list(a) + [k for k in b if k not in a]
    rows = [(k, _fmt(a.get(k)), _fmt(b.get(k))) for k in keys]
    w0 = max(len("metric"), *(len(r[0]) for r in rows))
    w1 = max(len(name_a), *(len(r[1]) for r in rows))
    w2 = max(len(name_b), *(len(r[2]) for r in rows))
    lines = [f"{'metric':<{w0}}  {name_a:<{w1}}  {name_b:<{w2}}", f"{'-' * w0}  {'-' * w1}  {'-' * w2}"]
    for k, va, vb in rows:
        mark = "" if va == vb else "  *"
        lines.append(f"{k:<{w0}}  {va:<{w1}}  {vb:<{w2}}{mark}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    loaded = []
    for d in (args.run_a, args.run_b):
        path = d / "metrics.json"
        try:
            loaded.append(json.loads(path.read_text()))
        except (OSError, json.JSONDecodeError) as exc:
            print(f"swarmgcs compare: {path}: cannot read metrics ({exc})", file=sys.stderr)
            return 2
    print(compare_table(loaded[0], loaded[1], str(args.run_a), str(args.run_b)))
    return 0
