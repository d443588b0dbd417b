"""A GCS in its own process, for the GCS-kill fault: fly the fleet, say ``flying``, keep flying
until SIGKILLed. ``python -m gcs.chaos.gcs_child JSON`` (keys: n, model, speed_factor, offset,
fly_s, out_dir: tlogs/ and ticks.jsonl go there; lockstep: [host, port] of the clock it runs, or null)."""

from __future__ import annotations

import asyncio
import dataclasses
import json
import sys
from pathlib import Path

from gcs.chaos.rig import Rig, bring_up, lockstep_clock, open_gcs
from gcs.logs import setup_from_env
from gcs.link.config import LinkOptions


async def main_async(cfg: dict) -> int:
    rig = Rig(n=cfg["n"], model=cfg["model"], speed_factor=cfg["speed_factor"], offset=cfg["offset"],
              link=LinkOptions(**cfg.get("link", {})))
    try:
        out_dir = Path(cfg["out_dir"]) if cfg.get("out_dir") else None
        address = tuple(cfg["lockstep"]) if cfg.get("lockstep") else None
        rig = dataclasses.replace(rig, lockstep=address is not None)
        async with lockstep_clock(rig, address) as clock, open_gcs(rig, cfg["offset"], out_dir=out_dir,  # type: ignore[arg-type]
                                                                   clock=clock) as gcs:
            await bring_up(gcs, None, rig.n)
            await gcs.clock.sleep(float(cfg.get("fly_s", 3.0)))
            print("flying", flush=True)
            await asyncio.Event().wait()  # until killed
    except (OSError, RuntimeError, TimeoutError) as exc:
        print(f"failed {type(exc).__name__}: {exc}", flush=True)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    setup_from_env()  # the chaos runner's --log-level
    return asyncio.run(main_async(json.loads(args[0])))


if __name__ == "__main__":
    raise SystemExit(main())
