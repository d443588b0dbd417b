"""``swarmgcs vehicles``: the ready line, clean shutdown without orphans, bad input."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SWARMGCS = [sys.executable, "-m", "apps.cli"]


def _worker_pids(marker: str) -> list[int]:
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmd = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if b"vehicles.worker" in cmd and marker.encode() in cmd:
                pids.append(int(proc.name))
    return pids


@pytest.mark.slow
def test_ready_line_and_clean_stop(port_offset):
    marker = f'"port_offset": {port_offset}'
    proc = subprocess.Popen([*SWARMGCS, "vehicles", "--count", "3", "--model", "point", "--processes", "2",
                             "--port-offset", str(port_offset), "--speed-factor", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()      # blocks until the launcher reports (bounded below)
        assert line == "ready: 3 vehicles\n"
        assert len(_worker_pids(marker)) == 2
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
        assert proc.stdout.read() == ""    # exactly one line on stdout
        assert _worker_pids(marker) == []
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in _worker_pids(marker):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_children_stop_when_the_launcher_is_killed(port_offset):
    marker = f'"port_offset": {port_offset}'
    proc = subprocess.Popen([*SWARMGCS, "vehicles", "--count", "2", "--model", "point",
                             "--port-offset", str(port_offset)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == "ready: 2 vehicles\n"
        children = _worker_pids(marker)
        assert len(children) == 2
        proc.kill()                        # no chance to clean up: the children see stdin close
        proc.wait(timeout=10)
        for pid in children:
            deadline = time.monotonic() + 15
            while Path(f"/proc/{pid}").exists() and _is_worker(pid) and time.monotonic() < deadline:
                time.sleep(0.05)           # polling the process table, bounded by the deadline
        assert [pid for pid in children if Path(f"/proc/{pid}").exists() and _is_worker(pid)] == []
    finally:
        for pid in _worker_pids(marker):
            os.kill(pid, signal.SIGKILL)


def _is_worker(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        return state != "Z" and b"vehicles.worker" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def test_bad_signing_key_exits_2(tmp_path):
    key = tmp_path / "key.bin"
    key.write_bytes(b"short")
    res = subprocess.run([*SWARMGCS, "vehicles", "--signing-key", str(key)], capture_output=True, text=True, timeout=30)
    assert res.returncode == 2
    assert str(key) in res.stderr and "32 bytes" in res.stderr
    assert res.stderr.count("\n") == 1


def test_bad_home_exits_2():
    res = subprocess.run([*SWARMGCS, "vehicles", "--home", "47.3,8.5"], capture_output=True, text=True, timeout=30)
    assert res.returncode == 2 and "--home" in res.stderr


def test_bad_lockstep_address_exits_2():
    res = subprocess.run([*SWARMGCS, "vehicles", "--lockstep", "localhost:notaport"], capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 2 and "--lockstep" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_port_in_use_exits_2_with_one_line(port_offset):
    import socket
    from px4_contract import sitl_ports
    blocker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    blocker.bind(("0.0.0.0", sitl_ports(0, offset=port_offset).api_local))
    try:
        res = subprocess.run([*SWARMGCS, "vehicles", "--count", "1", "--model", "point", "--port-offset",
                              str(port_offset)], capture_output=True, text=True, timeout=60)
        assert res.returncode == 2
        assert res.stdout == ""
        assert res.stderr.count("\n") == 1 and str(sitl_ports(0, offset=port_offset).api_local) in res.stderr
    finally:
        blocker.close()


@pytest.mark.slow
def test_one_vehicle_killed_alone_the_others_keep_flying(port_offset):
    marker = f'"port_offset": {port_offset}'
    proc = subprocess.Popen([*SWARMGCS, "vehicles", "--count", "2", "--model", "point",
                             "--port-offset", str(port_offset)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline() == "ready: 2 vehicles\n"
        first, = [p for p in _worker_pids(marker) if b'"instances": [0]' in Path(f"/proc/{p}/cmdline").read_bytes()]
        second, = [p for p in _worker_pids(marker) if p != first]
        os.kill(first, signal.SIGKILL)
        line = proc.stderr.readline()          # the launcher reports the loss (bounded by the test timeout)
        assert "exited" in line and "sysid 1" in line
        assert proc.poll() is None and _is_worker(second)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
        assert _worker_pids(marker) == []
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in _worker_pids(marker):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.slow
def test_signing_key_file_reaches_the_vehicles(tmp_path, port_offset):
    import asyncio

    from px4_contract import sitl_ports
    from vehicle_mavclient import Client
    from vehicles.mav_enums import MavCmd, MavResult

    key = os.urandom(32)
    key_file = tmp_path / "key.bin"
    key_file.write_bytes(key)
    remote = sitl_ports(0, offset=port_offset).api_remote

    async def body():
        signed = await Client.bind(remote, key=key)
        proc = await asyncio.create_subprocess_exec(
            *SWARMGCS, "vehicles", "--count", "1", "--model", "point", "--port-offset", str(port_offset),
            "--signing-key", str(key_file), stdout=asyncio.subprocess.PIPE)
        try:
            async with asyncio.timeout(60):
                assert await proc.stdout.readline() == b"ready: 1 vehicles\n"
            hb = await signed.heartbeat_from(1, 10.0)
            assert hb.get_msgbuf()[2] & 0x01
            assert await signed.command(1, MavCmd.COMPONENT_ARM_DISARM, 1) == MavResult.ACCEPTED
        finally:
            proc.terminate()
            await proc.wait()
            signed.transport.close()
    asyncio.run(body())


def test_lockstep_address_reaches_every_worker_config():
    import argparse
    import json

    from px4_contract import DEFAULT_HOME
    from vehicles import launcher, worker

    parser = argparse.ArgumentParser()
    launcher.add_arguments(parser)
    args = parser.parse_args(["--count", "3", "--processes", "2", "--lockstep", "127.0.0.1:4999"])
    args.lockstep_addr = ["127.0.0.1", 4999]   # what run() sets after checking --lockstep
    configs = launcher.worker_configs(args, DEFAULT_HOME, {})
    assert len(configs) == 2
    for cfg in configs:
        assert worker.config_from_json(json.dumps(cfg)).lockstep == ("127.0.0.1", 4999)
    args = parser.parse_args(["--count", "1"])
    assert worker.config_from_json(json.dumps(launcher.worker_configs(args, DEFAULT_HOME, {})[0])).lockstep is None
