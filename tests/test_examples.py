"""Every example in examples/ runs, and a user's controller named ``examples.custom_pd:JointPD``
runs from the command line (``hydroarm run`` and ``hydroarm rig run sim``) in the repository's
root folder, importable because the CLI puts the current folder on sys.path."""

from __future__ import annotations

import json
import runpy
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydroarm.sim import load_result

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p.stem for p in (ROOT / "examples").glob("*.py") if p.stem != "__init__")


def run_example(name: str, *args: str, capsys) -> str:
    """``python examples/NAME.py ARGS`` in this process (as a script: ``__main__``); its stdout."""
    argv = sys.argv
    sys.argv = [str(ROOT / "examples" / f"{name}.py"), *args]
    try:
        with pytest.raises(SystemExit) as done:
            runpy.run_path(sys.argv[0], run_name="__main__")
    finally:
        sys.argv = argv
    out = capsys.readouterr().out
    assert done.value.code == 0, out
    return out


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_every_example_has_a_test():
    assert set(EXAMPLES) == {"custom_pd", "pd_virtual_rig", "urdf_live_view", "appendix_a_vs_pinocchio",
                             "gym_baseline"}


def test_custom_pd_in_the_simulator(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = run_example("custom_pd", "--duration", "0.5", capsys=capsys)
    assert "with JointPD for 0.5 s: RMSE per joint" in out


@pytest.mark.long
def test_custom_pd_against_the_virtual_rig(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(ROOT)
    # (the deadline share is the loop's timing on a shared machine, not what this example shows)
    out = run_example("pd_virtual_rig", "--duration", "0.5", "--out", str(tmp_path / "log"), "--max-missed-pct", "100",
                      capsys=capsys)
    assert out.splitlines()[-1].startswith("safe state: yes"), out
    log = load_result(tmp_path / "log")
    assert log.status == "completed" and json.loads((tmp_path / "log" / "meta.json").read_text())["controller"] == \
        "joint-pd"


def test_gym_baseline_evaluates_afbsmc_as_a_policy(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = run_example("gym_baseline", "--episode-s", "0.2", "--seeds", "0", capsys=capsys)
    assert "afbsmc" in out and "closed valve" in out


def test_urdf_variant_with_the_live_view(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = run_example("urdf_live_view", "--urdf", "hydroarm_realistic.urdf", "--duration", "0.3", "--fast",
                      "--port", str(free_port()), capsys=capsys)
    assert "live view: http://127.0.0.1:" in out
    drawn = int(out.split("live view: ")[2].split()[0])
    assert drawn >= 1
    assert "on hydroarm_realistic.urdf: RMSE per joint" in out


def test_appendix_a_against_pinocchio(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = run_example("appendix_a_vs_pinocchio", "--states", "20", capsys=capsys)
    assert "corrected Appendix A/B equals Pinocchio to round-off" in out


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """The ``hydroarm`` command in a fresh interpreter that does not put the current folder on
    sys.path itself (``-I``, like the installed console script), so only the CLI can."""
    code = "import sys; from hydroarm.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-I", "-c", code, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_hydroarm_run_with_a_module_class_controller(tmp_path):
    done = _cli("run", "paper-sim-sine", "--controller", "examples.custom_pd:JointPD", "--set", "duration=0.3",
                "--out", str(tmp_path / "run"), "--no-progress", cwd=ROOT)
    assert done.returncode == 0, done.stderr
    res = load_result(tmp_path / "run")
    assert res.meta["controller"] == "joint-pd" and len(res) == 300 and np.abs(res.u).max() > 0.1
    assert res.scenario.controller.name == "examples.custom_pd:JointPD"


def test_hydroarm_rig_run_sim_with_a_module_class_controller(tmp_path):
    done = _cli("rig", "run", "sim", "--scenario", "paper-exp-sine-noload", "--controller",
                "examples.custom_pd:JointPD", "--duration", "0.3", "--approach", "0.2", "--out",
                str(tmp_path / "rig"), cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    log = load_result(tmp_path / "rig")
    assert log.status == "completed" and log.meta["controller"] == "joint-pd" and len(log) == 500


def test_an_unimportable_module_is_one_line_exit_2(tmp_path):
    done = _cli("run", "paper-sim-sine", "--controller", "no_such_module:Ctrl", "--set", "duration=0.1",
                cwd=tmp_path)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "cannot import module 'no_such_module'" in done.stderr


@pytest.mark.long
def test_hydroarm_compare_with_a_module_class_controller(tmp_path):
    done = _cli("compare", "paper-sim-sine", "--controllers", "pid,examples.custom_pd:JointPD", "--set",
                "duration=0.2", "--jobs", "1", "--out", str(tmp_path / "cmp"), cwd=ROOT)
    assert done.returncode == 0, done.stdout + done.stderr
    res = load_result(tmp_path / "cmp" / "examples.custom_pd.JointPD")
    assert res.meta["controller"] == "joint-pd" and len(res) == 200
    assert "examples.custom_pd:JointPD" in (tmp_path / "cmp" / "metrics.md").read_text()
