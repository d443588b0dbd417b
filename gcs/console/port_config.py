"""What a ``GcsPort`` is started with: the GCS, the swarm, the operator (tapped), the vehicles to
start, the quit policy and the 3-D view's options."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs.loop import GcsConfig
from gcs.loop.quit import QuitPolicy
from gcs.loop.vehicles_proc import VehicleSpec
from gcs.types import ControllerPair, CouzinParams, Environment, SwarmView, Tuning

__all__ = ["GcsPortConfig", "SourceTap", "WebOptions"]


class SourceTap:
    """Wraps the operator's ControllerSource so the console can show the last pair it produced
    (the loop calls ``sample`` on its thread; the UI reads ``last_pair``, a single reference)."""

    def __init__(self, source: Any, kind: str, record: Path | None = None,
                 header: dict[str, Any] | None = None) -> None:
        self.source = source
        self.kind = kind
        self.name = getattr(source, "name", kind)
        self.last_pair: ControllerPair | None = None
        # ``record``: every pair the loop samples also goes to this JSONL recording (vr_input's
        # format: replay it with operator.kind = "replay"), written as FILE.part until close()
        self._sampler = source
        if record is not None:
            from vr_input.replay import Recorder

            self._sampler = Recorder(source, record, header=header)

    def sample(self, t_s: float, view: SwarmView) -> ControllerPair:
        pair = self._sampler.sample(t_s, view)
        self.last_pair = pair
        return pair

    def close(self) -> None:
        close = getattr(self._sampler, "close", None)  # a Recorder closes its source too
        if close is not None:
            close()


@dataclass
class GcsPortConfig:
    gcs: GcsConfig
    params: CouzinParams
    environment: Environment
    tuning: Tuning
    source: SourceTap | None = None
    vehicles: VehicleSpec | None = None  # None: attach to vehicles already running
    expect_vehicles: int | None = None
    vehicles_timeout_s: float = 120.0
    on_quit: QuitPolicy = QuitPolicy.LAND
    quit_timeout_s: float = 10.0
    run_dir: Path | None = None
    vehicles_stderr: Path | None = None
    operator: dict[str, Any] | None = None  # the [operator] table the source was built from
    seed: int = 0
    web: WebOptions | None = None  # also serve the 3-D view (swarmgcs view) from this loop
    record_inputs: Path | None = None  # the operator's samples as a recording (RUN_DIR/inputs.jsonl)
    record_header: dict[str, Any] | None = None  # its header's extra fields (scenario, seed, made)
    # run the GCS on a lockstep clock listening here (gcs.loop.lockstep; ``gcs.speed_factor`` its
    # ceiling): the vehicles, started with this address, step only as it grants (swarmgcs soak)
    lockstep: tuple[str, int] | None = None


@dataclass(frozen=True)
class WebOptions:
    """``swarmgcs console --web``: where the browser view listens (docs/web.md)."""

    host: str = "127.0.0.1"
    port: int = 8765
    allow_remote: bool = False
    tls_cert: Path | None = None  # --tls: HTTPS/WSS with this certificate and key (gcs/web/tls.py)
    tls_key: Path | None = None


