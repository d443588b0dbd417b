"""The dispatcher: --help imports no subcommand, --version, a missing extra is one line and exit 2,
a run without matplotlib keeps its results, --log-level is exported to child processes."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

from apps import cli
from gcs import logs

HEAVY = ("textual", "numba", "aiohttp", "jsbsim", "pymavlink", "matplotlib", "dask", "scenarios.config", "gcs.loop")


def test_top_level_help_imports_no_subcommand_stack() -> None:
    code = ("import sys, contextlib, io\nfrom apps.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "    try: main(['--help'])\n    except SystemExit: pass\n"
            f"print([m for m in {HEAVY!r} if m in sys.modules]); print('sweep' in out.getvalue())")
    lines = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert lines == ["[]", "True"]  # nothing heavy loaded, and the command list is still there


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("swarmgcs ")


def _sweep_file(tmp_path: Path) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text('scenario = "milling"\n[fixed]\n"run.duration_s" = 1.0\n"vehicles.count" = 4\n'
                    '[grid]\n"run.seed" = [1]\n')
    return path


def test_sweep_on_a_cluster_without_dask_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("dask", "dask.distributed", "distributed"):
        monkeypatch.setitem(sys.modules, name, None)  # import dask -> ModuleNotFoundError, as when not installed
    rc = cli.main(["sweep", str(_sweep_file(tmp_path)), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert err == ["swarmgcs sweep: needs the [cluster] extra: pip install 'swarmgcs[cluster]'"]


def test_plot_without_matplotlib_names_the_extra(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delitem(sys.modules, "scenarios.plots", raising=False)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    (tmp_path / "timeseries.csv").write_text("t_s\n0\n")
    assert cli.main(["plot", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == "swarmgcs plot: needs the [plots] extra: pip install 'swarmgcs[plots]'"


def test_a_run_without_matplotlib_keeps_its_results(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.delitem(sys.modules, "scenarios.plots", raising=False)
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    out = tmp_path / "run"
    rc = cli.main(["run", "milling", "--out", str(out), "--quiet", "--set", "run.duration_s=2", "--set", "vehicles.count=4"])
    assert rc == 0
    assert "plots skipped: needs the [plots] extra" in capsys.readouterr().err
    assert json.loads((out / "metrics.json").read_text())["scenario"] == "milling"
    assert not list(out.glob("*.png"))


def test_log_level_reaches_children_and_the_run_log(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(logs.ENV_FILE, raising=False)
    monkeypatch.setenv(logs.ENV_LEVEL, "warning")
    out = tmp_path / "run"
    try:
        assert cli.main(["--log-level", "debug", "run", "milling", "--out", str(out), "--quiet", "--no-plots",
                         "--set", "run.duration_s=1", "--set", "vehicles.count=2"]) == 0
        assert os.environ[logs.ENV_LEVEL] == "debug"  # what a child process started now inherits
        assert logs.ENV_FILE not in os.environ  # the run is over: later children do not write into it
        text = (out / logs.LOG_NAME).read_text()
        assert "scenarios.run: run milling" in text
        assert logging.getLogger("numba").level == logging.WARNING  # third parties stay quiet
    finally:
        logs.setup("warning")


def test_bad_log_level_is_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["--log-level", "loud", "run", "milling"])
    assert exc.value.code == 2


def test_sweep_workers_append_to_the_sweep_log(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(logs.ENV_FILE, raising=False)
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('scenario = "milling"\n[fixed]\n"run.duration_s" = 0.5\n"vehicles.count" = 4\n'
                     '[grid]\n"run.seed" = [1, 2]\n')
    out = tmp_path / "out"
    try:
        assert cli.main(["sweep", str(sweep), "--out", str(out), "--workers", "1"]) == 0
    finally:
        logs.setup("warning")
    lines = [ln for ln in (out / logs.LOG_NAME).read_text().splitlines() if "scenarios.sweep: point" in ln]
    assert len(lines) == 2, lines  # one per point, written by the worker processes
    assert all("MainProcess" not in ln for ln in lines)


def test_vr_without_openvr_names_the_extra(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "openvr", None)
    assert cli.main(["vr", "probe"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs the [vr] extra: pip install 'swarmgcs[vr]'" in err[0]
