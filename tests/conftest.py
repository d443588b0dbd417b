"""Shared by every test directory: run ``async def`` tests, each in a fresh event loop, and give
tests that bind UDP ports a port offset of their own.

Hypothesis runs derandomized (profile ``suite``, below). The project has no pytest-asyncio; the hook below is all the async tests need (tests/link,
tests/loop, tests/console, tests/chaos, tests/hostile, tests/web).

Wall-clock bounds: a wait for a process or a fleet to come up (``wait_ready``, a worker's
"ready" line) guards "it comes up at all", so it is wide (60-120 s: a loaded 2-core box
imports numpy/numba/JSBSim slowly); flight behaviour is asserted on simulated time.

Ports: a test that binds MAVLink ports takes the ``port_offset`` fixture, an offset held under an
exclusive lock for the test's lifetime (``px4_contract.port_blocks``), so no two tests on this
machine, in this pytest process or in any other, fly on the same ports. Tests that must bind
PX4's real ports (14540.., 14549, 14550, 14580.., 18570..) take ``sitl_ports_lock`` instead."""

from __future__ import annotations

import asyncio
import fcntl
import inspect
import os
from collections.abc import Iterator

import pytest
from hypothesis import settings

from px4_contract.port_blocks import acquire_port_block

# The property tests draw the same examples in every run (a suite that fails at random blocks
# good work); HYPOTHESIS_PROFILE=explore draws new ones each run, to look for counterexamples.
settings.register_profile("suite", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "suite"))

SITL_PORTS_LOCK = "/tmp/swarmgcs-sitl-ports.lock"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The files that hold a ``slow`` test run first, each file's tests together and in order.
    make test hands each worker a whole file at a time (``--dist loadfile``) in this order
    (``--no-loadscope-reorder``: by default pytest-xdist sorts the files by how many tests each
    holds, which put the one-test flights last), so the long flights start early and the short
    files fill the two workers' last minutes (longest first); before, the web fleets and the
    browser ran last, side by side, and the suite waited on the last of them."""
    slow_files = {item.path for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.path not in slow_files)  # a stable sort: files stay whole


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem: pytest.Function) -> bool | None:
    if not inspect.iscoroutinefunction(pyfuncitem.obj):
        return None
    kwargs = {name: pyfuncitem.funcargs[name] for name in pyfuncitem._fixtureinfo.argnames}
    asyncio.run(pyfuncitem.obj(**kwargs))
    return True


@pytest.fixture(scope="session", autouse=True)
def _twin_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """alpha = 0 twins (scenarios.twin) go to a cache of this session's own, never the user's
    (subprocesses inherit the variable)."""
    old = os.environ.get("SWARMGCS_TWIN_CACHE")
    os.environ["SWARMGCS_TWIN_CACHE"] = str(tmp_path_factory.mktemp("twins"))
    yield
    if old is None:
        os.environ.pop("SWARMGCS_TWIN_CACHE", None)
    else:
        os.environ["SWARMGCS_TWIN_CACHE"] = old


@pytest.fixture
def port_offset() -> Iterator[int]:
    """A port offset for up to 50 vehicles and their GCS, this test's alone until it ends."""
    with acquire_port_block() as block:
        yield block.offset


@pytest.fixture(scope="session")
def session_port_offset() -> Iterator[int]:
    """Like ``port_offset``, held for the whole session (for session-scoped stacks)."""
    with acquire_port_block() as block:
        yield block.offset


@pytest.fixture
def sitl_ports_lock() -> Iterator[None]:
    """Held while a test binds PX4's own ports, so no two such tests (in any process) overlap."""
    with open(SITL_PORTS_LOCK, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
