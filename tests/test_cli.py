"""The CLI as a user meets it: --help everywhere, --version, one-line errors with exit code 2."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hydroarm import __version__
from hydroarm.cli import COMMANDS, build_parser, main


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hydroarm.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return list(action.choices)


def test_every_command_has_help(capsys):
    names = subcommands()
    assert len(names) == len(COMMANDS)
    for name in names:
        with pytest.raises(SystemExit) as info:
            main([name, "--help"])
        assert info.value.code == 0
        assert "usage: hydroarm " + name in capsys.readouterr().out


def test_version(capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert __version__ in capsys.readouterr().out


def test_scenarios_lists_the_builtins(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("paper-sim-sawtooth", "paper-sim-sine", "paper-sim-taskspace", "paper-exp-sine-noload",
                 "paper-exp-sine-5kg", "paper-exp-step"):
        assert name in out


@pytest.mark.parametrize("args, message", [
    (["run", "no-such-scenario"], "built-in scenarios: "),
    (["run", "paper-sim-sine", "--controller", "magic"], "valid: "),
    (["compare", "paper-sim-sine", "--controllers", "bsmc,magic"], "valid: "),
    (["run", "paper-sim-sine", "--set", "duratio=3"], "unknown field duratio"),
    (["run", "paper-sim-sine", "--set", "duration=abc"], "duration: expected a number, got 'abc'"),
    (["run", "paper-sim-sine", "--set", "novalue"], "expected KEY=VALUE"),
    (["run", "paper-sim-sine", "--set", "payload.masses=[5,-1,5,0]"], r"payload.masses\[1\]"),
    (["report", "/nonexistent/result"], "not a hydroarm result folder"),
    (["frobnicate"], "invalid choice"),
])
def test_user_errors_are_one_line_exit_2(args, message):
    proc = cli(*args)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    import re

    assert re.search(message, lines[0]), lines[0]


def test_unwritable_output_folder(tmp_path):
    """A path under a regular file cannot be created, whoever runs the test (root included)."""
    f = tmp_path / "file"
    f.write_text("x")
    proc = cli("run", "paper-sim-sine", "--set", "duration=0.01", "--out", str(f / "sub"))
    assert proc.returncode == 2, proc.stderr
    assert "cannot create output folder" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_play_exports_standalone_html(tmp_path):
    from hydroarm.sim import load_scenario, simulate
    from tests.sim.helpers import JointPD

    sc = load_scenario("paper-sim-sine", overrides={"duration": 0.5})
    simulate(sc, progress=False, controller=JointPD(sc.dt_control)).save(tmp_path / "run")
    html = tmp_path / "run.html"
    proc = cli("play", str(tmp_path / "run"), "--html", str(html), "--fps", "20")
    assert proc.returncode == 0, proc.stderr
    text = html.read_text()
    assert len(text) > 50_000 and "<html" in text.lower()
    assert "http://" not in text.split("<script", 1)[0]  # no external resources before the scripts
    bad = cli("play", str(tmp_path / "run"), "--speed", "0")
    assert bad.returncode == 2 and "--speed must be > 0" in bad.stderr
