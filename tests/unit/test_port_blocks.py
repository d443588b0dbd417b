"""Port blocks (px4_contract.port_blocks): disjoint by construction, exclusive across processes,
and skipped when someone binds their ports without taking the lock."""

from __future__ import annotations

import socket
import subprocess
import sys
import textwrap

from px4_contract import sitl_ports
from px4_contract.port_blocks import BLOCK_VEHICLES, BLOCKS, acquire_port_block, block_ports


def test_blocks_are_disjoint_from_each_other_and_from_px4s_ports() -> None:
    assert len(BLOCKS) >= 20  # room for many concurrent test runs
    seen = block_ports(0)
    for offset in BLOCKS:
        ports = block_ports(offset)
        assert not ports & seen, offset
        assert max(ports) < 32768  # below the ephemeral range: client sockets never take them
        seen |= ports


def test_a_block_covers_every_port_of_its_fleet() -> None:
    for offset in (BLOCKS[0], BLOCKS[-1]):
        ports = block_ports(offset)
        for i in range(BLOCK_VEHICLES):
            for unique in (False, True):
                p = sitl_ports(i, unique_ports=unique, offset=offset)
                assert {p.api_local, p.api_remote, p.gcs_local, p.gcs_remote} <= ports


def test_two_holders_never_share_a_block_and_release_frees_it() -> None:
    a = acquire_port_block()
    b = acquire_port_block()
    try:
        assert a.offset != b.offset
    finally:
        b.release()
    c = acquire_port_block()  # b's block is free again (a is still held)
    try:
        assert c.offset != a.offset
    finally:
        c.release()
        a.release()


def test_a_block_held_by_another_process_is_skipped() -> None:
    script = textwrap.dedent("""
        import sys
        from px4_contract.port_blocks import acquire_port_block
        b = acquire_port_block()
        print(b.offset, flush=True)
        sys.stdin.read()  # hold it until the parent closes our stdin
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True)
    try:
        held = int(child.stdout.readline())  # type: ignore[union-attr]
        mine = [acquire_port_block() for _ in range(3)]
        try:
            assert held not in {m.offset for m in mine}
        finally:
            for m in mine:
                m.release()
    finally:
        child.stdin.close()  # type: ignore[union-attr]
        child.wait(timeout=30)


def test_a_block_whose_ports_someone_bound_without_the_lock_is_skipped() -> None:
    probe = acquire_port_block()
    offset = probe.offset
    probe.release()
    squatter = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    squatter.bind(("127.0.0.1", sitl_ports(3, offset=offset).gcs_local))
    try:
        got = [acquire_port_block() for _ in range(2)]
        try:
            assert offset not in {g.offset for g in got}
        finally:
            for g in got:
                g.release()
    finally:
        squatter.close()


def test_no_test_derives_its_ports_from_the_pid() -> None:
    """Offsets like ``2000 + (pid % 50) * 200`` collide when two runs' pids agree: tests take
    the ``port_offset`` fixture (tests/conftest.py) instead."""
    from pathlib import Path
    import re

    root = Path(__file__).resolve().parents[1]
    pattern = re.compile(r"getpid\(\)\s*[%+]")
    offenders = [str(p.relative_to(root)) for p in root.rglob("*.py")
                 if p.name != Path(__file__).name and pattern.search(p.read_text(encoding="utf-8"))]
    assert not offenders, offenders
