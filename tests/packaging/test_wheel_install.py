"""``pip install .`` as a wheel, not editable: a fresh venv, run from a folder outside the repo.

The wheel is built from the files git tracks (plus the web bundle when it was built), so a data
file that is not package data, or code that finds files relative to the checkout, fails here.
To stay fast and offline-friendly the venv gets the wheel with ``--no-deps`` and this
interpreter's installed dependencies as symlinks in its site-packages (everything but our own
packages and the editable install's hooks; the test checks that ``gcs`` is imported from the
venv). Building needs setuptools>=77 from pip's cache or the registry.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # run early (tests/conftest.py orders the slow files first)

ROOT = Path(__file__).resolve().parents[2]
OURS = ("apps", "gcs", "vehicles", "vr_input", "scenarios", "px4_contract", "swarmgcs", "__editable__", "_swarmgcs", "__pycache__")
VERSION = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["version"]


def _tracked_files() -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs a git checkout to know which files are the source")
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                         check=True, capture_output=True).stdout
    return [f for f in out.decode().split("\0") if f and (ROOT / f).is_file()]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A venv holding only the wheel; returns its bin directory."""
    tmp = tmp_path_factory.mktemp("wheel")
    src = tmp / "src"
    for rel in _tracked_files():
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, src / rel)
    bundle = ROOT / "gcs" / "web" / "static"
    if (bundle / "index.html").is_file():
        shutil.copytree(bundle, src / "gcs" / "web" / "static")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", str(src), "-w", str(tmp / "dist")],
                   check=True, timeout=240)
    wheels = list((tmp / "dist").glob("swarmgcs-*.whl"))
    assert len(wheels) == 1, wheels
    venv = tmp / "venv"
    subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv", "--without-pip", str(venv)],
                   check=True, timeout=120)
    py = venv / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet", "--no-deps",
                    str(wheels[0])], check=True, timeout=240)
    purelib = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  check=True, capture_output=True, text=True).stdout.strip())
    for site_dir in {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}:
        for entry in Path(site_dir).iterdir():  # the dependencies, linked in; not our own install
            if not entry.name.startswith(OURS) and not (purelib / entry.name).exists():
                (purelib / entry.name).symlink_to(entry)
    return venv / "bin"


def _run(bin_dir: Path, *args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SWARMGCS_LOG_FILE")}
    return subprocess.run([str(bin_dir / "swarmgcs"), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_the_wheel_carries_the_code_and_its_data(installed: Path, tmp_path: Path) -> None:
    code = ("import gcs, scenarios.catalog as c, gcs.web.server as w, vehicles.f450 as f; "
            "print(gcs.__file__); print(','.join(c.shipped_names())); print((w.DEFAULT_DIST / 'index.html').is_file()); "
            "print(sorted(p.name for p in (f._jsbsim_root() / 'aircraft' / f.MODEL).iterdir()))")
    out = subprocess.run([str(installed / "python"), "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         check=True, timeout=120).stdout.splitlines()
    assert Path(out[0]).is_relative_to(installed.parent), f"gcs imported from {out[0]}, not from the venv"
    assert {"canyon", "milling", "pulse"} <= set(out[1].split(","))
    assert out[2] == str((ROOT / "gcs" / "web" / "static" / "index.html").is_file())  # the bundle, when built
    assert "F450_swarmgcs.xml" in out[3] and "swarmgcs_fcs.xml" in out[3]
    tcss = subprocess.run([str(installed / "python"), "-c",
                           "from gcs.resources import data_path; print(data_path('gcs.console', 'console.tcss').is_file(),"
                           " data_path('scenarios', 'recordings').is_dir(), data_path('gcs', 'py.typed').is_file())"],
                          cwd=tmp_path, capture_output=True, text=True, check=True).stdout.split()
    assert tcss == ["True", "True", "True"]


def test_version_from_any_directory(installed: Path, tmp_path: Path) -> None:
    proc = _run(installed, "--version", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"swarmgcs {VERSION}"


def test_run_a_shipped_scenario_by_name_outside_the_repo(installed: Path, tmp_path: Path) -> None:
    proc = _run(installed, "run", "canyon", "--backend", "kinematic", "--quiet", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    run_dir = tmp_path / "runs" / "canyon-kinematic"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["scenario"] == "canyon" and metrics["backend"] == "kinematic" and metrics["n_agents"] == 16
    assert metrics["traversed"] is True  # the canyon's scripted operator gets the swarm through the gap
    rows = (run_dir / "timeseries.csv").read_text().splitlines()
    assert len(rows) > 100
    assert (run_dir / "order.png").stat().st_size > 0
    assert "run canyon: backend kinematic" in (run_dir / "swarmgcs.log").read_text()


def test_a_name_that_is_neither_file_nor_shipped(installed: Path, tmp_path: Path) -> None:
    proc = _run(installed, "run", "canyno", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "canyno" in lines[0] and "canyon, canyon_milling" in lines[0] and "pulse" in lines[0], proc.stderr
