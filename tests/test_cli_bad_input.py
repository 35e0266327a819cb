"""Bad command-line input: exit code 2, one line on stderr, no traceback, and nothing run.

Each case is given to :func:`hydroarm.cli.main` in this process. A value that argparse's type
rejects ends in ``SystemExit(2)`` before any command starts; a value that a command rejects ends in
a :class:`~hydroarm.errors.HydroarmError` that ``main`` turns into one line and 2.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from hydroarm.cli import main
from hydroarm.sim.scenario import REQUIRED_FIELDS


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``hydroarm ARGV``."""
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse's usage error
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _one_line_error(code: int, err: str, *needles: str) -> None:
    assert code == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, (n, err)


# ---- hydroarm rig virtual / rig run: ports, rates, durations, priorities -------------------------

@pytest.mark.parametrize("option, value, needle", [
    ("--port", "99999", "port number 0..65535, got 99999"),
    ("--port", "-1", "port number 0..65535, got -1"),
    ("--port", "udp", "port number 0..65535, got 'udp'"),
    ("--rate", "0", "finite number > 0, got '0'"),
    ("--rate", "nan", "finite number > 0, got 'nan'"),
    ("--rate", "inf", "finite number > 0, got 'inf'"),
    ("--duration", "-1", "finite number > 0, got '-1'"),
    ("--duration", "0", "finite number > 0, got '0'"),
    ("--rt-priority", "200", "SCHED_FIFO priority 1..99, got 200"),
    ("--rt-priority", "0", "SCHED_FIFO priority 1..99, got 0"),
])
def test_rig_virtual_rejects_out_of_range_options(capsys, option, value, needle):
    code, out, err = _cli(capsys, "rig", "virtual", option, value)
    _one_line_error(code, err, f"argument {option}", needle)
    assert "serving" not in out  # nothing was started


@pytest.mark.parametrize("argv, needles", [
    (("--pacing", "fast"), ("argument --pacing", "invalid choice: 'fast'")),
    (("--pacing", "spin", "--yield-us", "700"),
     ("virtual rig yield must be in [0, 500] [us] (half a period), got 700",)),
    (("--pacing", "spin", "--yield-us", "-1"), ("virtual rig yield must be in [0, 500] [us]", "got -1 [us]")),
    (("--pacing", "spin", "--yield-us", "nan"), ("virtual rig yield must be in [0, 500] [us]", "got nan [us]")),
    (("--rate", "500", "--yield-us", "1500"), ("virtual rig yield must be in [0, 1000] [us] (half a period)",)),
])
def test_rig_virtual_rejects_a_bad_pacing(capsys, argv, needles):
    code, out, err = _cli(capsys, "rig", "virtual", "--port", "0", "--duration", "1", *argv)
    _one_line_error(code, err, *needles)
    assert "serving" not in out  # nothing was started


@pytest.mark.parametrize("option, value, needle", [
    ("--duration", "-1", "finite number > 0, got '-1'"),
    ("--rt-priority", "200", "SCHED_FIFO priority 1..99, got 200"),
])
def test_rig_run_rejects_out_of_range_options(capsys, option, value, needle):
    code, _, err = _cli(capsys, "rig", "run", "sim", "--scenario", "paper-exp-sine-noload", option, value)
    _one_line_error(code, err, f"argument {option}", needle)


def test_the_range_limits_themselves_are_accepted():
    """The bounds are inclusive where the range is: port 0 and 65535, priority 1 and 99."""
    from hydroarm.commands._common import port_arg, positive_float_arg, positive_int_arg, rt_priority_arg

    assert (port_arg("0"), port_arg("65535")) == (0, 65535)
    assert (rt_priority_arg("1"), rt_priority_arg("99")) == (1, 99)
    assert positive_float_arg("1e-3") == 1e-3 and positive_int_arg("1") == 1


# ---- hydroarm check-urdf --states -----------------------------------------------------------------

@pytest.mark.parametrize("states", ["0", "-3", "many"])
def test_check_urdf_needs_at_least_one_state(capsys, states):
    code, out, err = _cli(capsys, "check-urdf", "hydroarm.urdf", "--states", states)
    _one_line_error(code, err, "argument --states", "integer >= 1")
    assert "agrees" not in out and "equals" not in out


# ---- hydroarm compare --controllers ----------------------------------------------------------------

def test_compare_refuses_a_controller_named_twice(capsys, tmp_path):
    code, out, err = _cli(capsys, "compare", "paper-sim-sine", "--controllers", "bsmc,afbsmc,bsmc",
                          "--out", str(tmp_path / "cmp"))
    _one_line_error(code, err, "--controllers: bsmc named more than once")
    assert not (tmp_path / "cmp").exists()  # refused before anything ran


@pytest.mark.parametrize("value", ["", " , ,"])
def test_compare_refuses_an_empty_controller_list(capsys, tmp_path, value):
    code, _, err = _cli(capsys, "compare", "paper-sim-sine", "--controllers", value, "--out", str(tmp_path / "cmp"))
    _one_line_error(code, err, "--controllers: no controller named in", "e.g. --controllers bsmc,afbsmc")
    assert "unknown []" not in err


# ---- scenario files that cannot be read or name nothing to run ------------------------------------

def test_a_scenario_file_of_non_utf8_bytes(capsys, tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes('name = "bras hydraulique à 3 axes"\n'.encode("latin-1"))
    code, _, err = _cli(capsys, "run", str(f), "--out", str(tmp_path / "out"))
    _one_line_error(code, err, str(f), "not UTF-8 text", "byte 25 is 0xe0")


def test_an_empty_scenario_file_names_the_required_fields(capsys, tmp_path):
    f = tmp_path / "empty.toml"
    f.write_text("")
    code, _, err = _cli(capsys, "run", str(f), "--out", str(tmp_path / "out"))
    _one_line_error(code, err, str(f), "missing required field(s) duration, dt_control, reference.type")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("drop", REQUIRED_FIELDS)
def test_each_required_field_is_required(tmp_path, drop):
    """A complete file without one required field is refused naming that field only; an override
    may supply it."""
    from hydroarm.errors import ScenarioError
    from hydroarm.sim import load_scenario

    full = {"duration": "duration = 1.0", "dt_control": "dt_control = 1e-3",
            "reference.type": '[reference]\ntype = "joint-sine"'}  # the table last: keys after it belong to it
    f = tmp_path / "partial.toml"
    f.write_text("\n".join(v for k, v in full.items() if k != drop) + "\n")
    with pytest.raises(ScenarioError, match=r"missing required field\(s\) " + re.escape(drop) + ": ") as info:
        load_scenario(f)
    assert "\n" not in str(info.value)
    value = {"duration": 1.0, "dt_control": 1e-3, "reference.type": "joint-sine"}[drop]
    assert load_scenario(f, {drop: value}).duration == 1.0


def test_every_built_in_scenario_sets_the_required_fields():
    from hydroarm.sim import load_scenario
    from hydroarm.sim.scenario import builtin_scenarios

    for name in builtin_scenarios():
        load_scenario(name)  # raises if one is missing


# ---- hydroarm play: --fps and --html targets -------------------------------------------------------

@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("play") / "run"
    assert main(["run", "paper-exp-sine-noload", "--set", "duration=0.05", "--out", str(out), "--no-progress"]) == 0
    return out


def test_play_fps_zero_is_refused_like_any_other_bad_rate(capsys, result_dir, tmp_path):
    page = tmp_path / "page.html"
    code, _, err = _cli(capsys, "play", str(result_dir), "--fps", "0", "--html", str(page))
    _one_line_error(code, err, "fps must be in (0, 240] [1/s], got 0.0")
    assert not page.exists()


def test_play_html_under_a_regular_file(capsys, result_dir, tmp_path):
    plain = tmp_path / "notes.txt"
    plain.write_text("a file, not a folder")
    code, _, err = _cli(capsys, "play", str(result_dir), "--html", str(plain / "page.html"))
    _one_line_error(code, err, f"--html: {str(plain)!r} is not a folder")


def test_play_html_into_an_unwritable_folder(capsys, result_dir, tmp_path):
    if os.geteuid() == 0:  # root writes through permission bits; sysfs refuses new files to root too
        folder = Path("/sys")
    else:
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
    code, _, err = _cli(capsys, "play", str(result_dir), "--html", str(folder / "page.html"))
    _one_line_error(code, err, f"--html: cannot write {str(folder / 'page.html')!r}")
    assert not (folder / "page.html").exists()


# ---- hydroarm check-urdf on a URDF with a negative mass ---------------------------------------------

@pytest.mark.parametrize("masses, needle", [([1.0, -2.0, 1.0], "link 'l1' has mass -2 [kg]"),
                                            ([1.0, 1.0, -0.5], "link 'l2' has mass -0.5 [kg]")])
def test_a_negative_mass_is_named_not_called_zero(capsys, tmp_path, masses, needle):
    """A negative mass is its own error (it used to read "moves no mass" when the subtree summed <= 0)."""
    from tests.test_cli_check_urdf import chain

    f = tmp_path / "negative.urdf"
    f.write_text(chain(["revolute", "revolute", "revolute"], masses))
    code, out, err = _cli(capsys, "check-urdf", str(f))
    _one_line_error(code, err, needle, "finite and >= 0")
    assert "zero mass" not in err and out == ""
