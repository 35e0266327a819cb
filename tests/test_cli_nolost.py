"""Nothing lost, nothing misleading: damaged and stale result folders, mixed scenarios, and runs
stopped by SIGINT / SIGTERM (partial results kept, status "interrupted", prompt exits)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
import zipfile

import numpy as np
import pytest

from hydroarm.sim import load_result, load_scenario, simulate
from tests.sim.helpers import JointPD

HYDROARM = [sys.executable, "-m", "hydroarm.cli"]


def cli(*args, timeout=300):
    return subprocess.run([*HYDROARM, *args], capture_output=True, text=True, timeout=timeout)


def one_line_error(proc, code=2):
    """The exit code, one line on stderr, no traceback; returns the line."""
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


def save_run(path, scenario="paper-sim-sine", duration=0.3, **overrides):
    sc = load_scenario(scenario, overrides={"duration": duration, **overrides})
    return simulate(sc, progress=False, controller=JointPD(sc.dt_control)).save(path)


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    return save_run(tmp_path_factory.mktemp("good") / "run")


# ---- damaged folders ------------------------------------------------------------------------

def _copy(good, dst):
    dst.mkdir()
    for p in good.iterdir():
        (dst / p.name).write_bytes(p.read_bytes())
    return dst


def _truncate(d):
    data = (d / "result.npz").read_bytes()
    (d / "result.npz").write_bytes(data[: len(data) // 2])


def _empty(d):
    (d / "result.npz").write_bytes(b"")


def _crc(d):
    """Flip bytes inside the compressed data of one member (the zip directory stays intact)."""
    path = d / "result.npz"
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("q.npy")
    data = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for k in range(start + 20, start + min(info.compress_size, 400), 7):
        data[k] ^= 0x5A
    path.write_bytes(bytes(data))


def _bad_meta(d):
    (d / "meta.json").write_text('{"status": "completed", ')


def _no_scenario(d):
    (d / "scenario.toml").unlink()


def _bad_scenario(d):
    (d / "scenario.toml").write_bytes(b"name = \xff\xfe [[[")


def _unequal(d):
    with np.load(d / "result.npz") as f:
        series = {k: f[k] for k in f.files}
    series["q"] = series["q"][:-5]
    np.savez_compressed(d / "result.npz", **series)


DAMAGE = {"truncated": (_truncate, "damaged or truncated"), "empty": (_empty, "damaged or truncated"),
          "crc": (_crc, "damaged or truncated"), "bad-meta": (_bad_meta, r"meta\.json.*damaged"),
          "no-scenario": (_no_scenario, "no scenario.toml"), "bad-scenario": (_bad_scenario, "does not parse"),
          "unequal-series": (_unequal, "one row per time sample")}


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_damaged_result_is_one_line_for_report_and_play(good, tmp_path, case):
    import re

    damage, message = DAMAGE[case]
    d = _copy(good, tmp_path / case)
    damage(d)
    for args in (["report", str(d), "--out", str(tmp_path / "fig")],
                 ["play", str(d), "--html", str(tmp_path / "x.html")]):
        line = one_line_error(cli(*args))
        assert re.search(message, line), line


def test_damage_is_really_damage(good, tmp_path):
    """The corruptions above break the file numpy reads (the CRC case fails on reading, not on
    opening), so the checks in load_result are what turns them into one line."""
    d = _copy(good, tmp_path / "crc")
    _crc(d)
    with pytest.raises(Exception) as info:
        with np.load(d / "result.npz") as f:
            f["q"]
    assert not isinstance(info.value, AssertionError)


# ---- stale files and folders ----------------------------------------------------------------

def test_run_again_removes_the_older_csv_and_mat(tmp_path):
    out = tmp_path / "out"
    first = cli("run", "paper-sim-sine", "--set", "duration=0.1", "--out", str(out), "--csv", "--mat")
    assert first.returncode == 0, first.stderr
    assert (out / "result.csv").is_file() and (out / "result.mat").is_file()
    again = cli("run", "paper-sim-sine", "--set", "duration=0.2", "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert sorted(p.name for p in out.iterdir()) == ["meta.json", "metrics.json", "result.npz", "scenario.toml"]
    assert len(load_result(out)) == 200


def test_save_replaces_every_file_of_an_older_result(good, tmp_path):
    d = _copy(good, tmp_path / "d")
    (d / "result.csv").write_text("old")
    res = load_result(good)
    res.save(d, mat=True)
    assert not (d / "result.csv").exists() and (d / "result.mat").is_file()
    assert not [p for p in d.iterdir() if p.name.startswith(".")]  # no temporary folder left


def _fake_compare(tmp_path, names):
    parent = tmp_path / "cmp"
    for n in names:
        save_run(parent / n)
        meta = json.loads((parent / n / "meta.json").read_text())
        (parent / n / "meta.json").write_text(json.dumps(dict(meta, controller=n)))
    (parent / "metrics.json").write_text(json.dumps({n: {} for n in names}))
    (parent / "figures").mkdir()
    (parent / "figures" / "joint_tracking.png").write_bytes(b"the comparison's figure")
    return parent


@pytest.mark.long
def test_report_of_some_compare_results_keeps_the_compare_figures(tmp_path):
    parent = _fake_compare(tmp_path, ["pid", "bsmc", "afbsmc"])
    proc = cli("report", str(parent / "pid"), str(parent / "bsmc"))
    assert proc.returncode == 0, proc.stderr
    assert (parent / "figures" / "joint_tracking.png").read_bytes() == b"the comparison's figure"
    own = parent / "report-pid+bsmc"
    assert (own / "joint_tracking.png").is_file() and str(own) in proc.stdout
    assert sorted(json.loads((own / "metrics.json").read_text())) == ["bsmc", "pid"]
    # all of them: the comparison's own figures are redrawn
    proc = cli("report", *(str(parent / n) for n in ("pid", "bsmc", "afbsmc")))
    assert proc.returncode == 0, proc.stderr
    assert (parent / "figures" / "joint_tracking.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.long
def test_report_refuses_results_of_different_scenarios(tmp_path):
    a = save_run(tmp_path / "a", "paper-sim-sine")
    b = save_run(tmp_path / "b", "paper-sim-sawtooth")
    line = one_line_error(cli("report", str(a), str(b), "--out", str(tmp_path / "fig")))
    assert "different scenarios" in line and "reference" in line
    c = save_run(tmp_path / "c", "paper-sim-sine", seed=99)  # same scenario, other noise: accepted
    assert cli("report", str(a), str(c), "--out", str(tmp_path / "fig")).returncode == 0


# ---- interrupts -----------------------------------------------------------------------------

def _start(args, **kw):
    return subprocess.Popen([*HYDROARM, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _wait_for_line(stream, needle, timeout):
    """Read lines from a pipe (in a thread) until one contains needle; returns the lines read."""
    lines, found = [], threading.Event()

    def read():
        for line in stream:
            lines.append(line)
            if needle in line:
                found.set()
                break

    threading.Thread(target=read, daemon=True).start()
    assert found.wait(timeout), f"no {needle!r} within {timeout} s: {lines}"
    return lines


@pytest.mark.long
@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_run_keeps_a_partial_result(good, tmp_path, sig, code):
    out = _copy(good, tmp_path / "out")  # an older, completed result sits in the folder
    proc = _start(["run", "paper-sim-sine", "--set", "duration=200", "--out", str(out), "--csv"])
    head = _wait_for_line(proc.stderr, "simulating 200 [s]", timeout=120)
    time.sleep(1.5)
    proc.send_signal(sig)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 20.0
    lines = [ln for ln in (head + err.splitlines(keepends=True)) if ln.strip()]
    assert proc.returncode == code, (proc.returncode, lines)
    assert "Traceback" not in "".join(lines)
    assert len(lines) == 2, lines  # the start line and the one interrupt line
    assert "interrupted" in lines[1] or "terminated" in lines[1]
    res = load_result(out)
    assert res.status == "interrupted" and 0 < len(res) < 200000
    assert np.all(np.diff(res.t) > 0) and np.isfinite(res.q).all()
    assert json.loads((out / "metrics.json").read_text())["status"] == "interrupted"
    assert (out / "result.csv").is_file()  # the files asked for are written for the partial run too
    rep = cli("report", str(out), "--out", str(tmp_path / "fig"))
    assert rep.returncode == 0, rep.stderr
    assert "interrupted" in rep.stdout and (tmp_path / "fig" / "joint_tracking.png").is_file()
    html = cli("play", str(out), "--html", str(tmp_path / "p.html"), "--fps", "10")
    assert html.returncode == 0, html.stderr
    assert (tmp_path / "p.html").stat().st_size > 10_000


@pytest.mark.long
def test_sigint_in_the_first_second_always_stops_the_run(good, tmp_path):
    """While the compiled kernels load (the first second or, on a loaded machine, the first few),
    Ctrl-C used to be dropped inside numba's ctypes callbacks and the run went on to exit 0.
    Twenty tries, two at a time, each with SIGINT at a random moment between 0.2 s and the time
    the loop starts (measured first): every one ends with exit 130 and one line. The older
    result of the folder is removed once the run has begun (after its scenario is validated);
    before that the folder is not touched."""
    run = ["run", "paper-sim-sine", "--set", "duration=30", "--no-progress"]
    t0 = time.monotonic()
    probe = _start(["run", "paper-sim-sine", "--set", "duration=30", "--out", str(tmp_path / "probe")])
    _wait_for_line(probe.stderr, "simulating", timeout=120)
    loading = time.monotonic() - t0  # start-up, imports and kernel loading
    probe.send_signal(signal.SIGINT)
    probe.communicate(timeout=30)
    rng = random.Random(4)
    t_start = time.monotonic()
    for pair in range(10):
        outs = [_copy(good, tmp_path / f"out{pair}-{k}") for k in range(2)]
        delays = [rng.uniform(0.2, max(0.5, loading)) for _ in outs]
        t0 = time.monotonic()
        procs = [_start([*run, "--out", str(out)]) for out in outs]
        for k in np.argsort(delays):
            time.sleep(max(0.0, t0 + delays[k] - time.monotonic()))
            procs[k].send_signal(signal.SIGINT)
        for proc, out, delay in zip(procs, outs, delays, strict=True):
            _, err = proc.communicate(timeout=60)
            assert proc.returncode == 130, (pair, delay, proc.returncode, err)
            assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
            if (out / "result.npz").exists():  # interrupted once the run began, or before it touched the folder
                res = load_result(out)
                untouched = (out / "meta.json").read_bytes() == (good / "meta.json").read_bytes()
                assert res.status == "interrupted" or (untouched and "partial" not in err), (delay, res.status, err)
    assert time.monotonic() - t_start < 90.0


_SWALLOWED = """
import os, signal, sys, time
from hydroarm import cli

def command(args):
    if args.send:
        try:  # as trimesh guards its optional imports: the interrupt is kept as an object
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5.0)
        except BaseException as exc:
            wrapped = exc
    raise TypeError("unsupported operand type(s) for |: 'ExceptionWrapper' and 'NoneType'")

class Parser:
    def parse_args(self, argv):
        return type("Args", (), {"command": "run", "func": staticmethod(command), "send": argv == ["send"]})()

cli.build_parser = Parser
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.parametrize("send", [True, False])
def test_an_interrupt_a_library_swallowed_is_still_an_interrupt(send):
    """Ctrl-C during an import that a library guards with ``except BaseException`` (trimesh, under
    yourdfpy) comes back as an unrelated error: it still ends with exit 130 and one line. The
    same error without a signal is a programming error and keeps its traceback."""
    r = subprocess.run([sys.executable, "-c", _SWALLOWED, *(["send"] if send else [])], capture_output=True,
                       text=True, timeout=60)
    if send:
        assert one_line_error(r, code=130) == "hydroarm run: interrupted"
    else:
        assert r.returncode == 1 and "Traceback" in r.stderr and "ExceptionWrapper" in r.stderr


def _compare_results(out, names):
    """Status of each controller's result in a comparison folder (None: no result)."""
    return {n: (load_result(out / n).status if (out / n / "result.npz").exists() else None) for n in names}


def _wait_for_workers_in_their_runs(proc, workers: int = 2, cpu_s: float = 6.0, timeout: float = 120.0) -> None:
    """Until each of the comparison's ``workers`` processes has used ``cpu_s`` of CPU time: past
    its imports and kernel loading (about 2.5 s of CPU, however loaded the machine), so in its run.
    CPU time, not a wall-clock sleep, so a machine busy with other work does not fool it."""
    import psutil

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        busy = 0
        for child in psutil.Process(proc.pid).children(recursive=True):
            try:
                t = child.cpu_times()
                busy += (t.user + t.system) >= cpu_s
            except psutil.NoSuchProcess:
                pass
        if busy >= workers:
            return
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.1)
    raise AssertionError(f"the comparison's workers did not reach {cpu_s} s of CPU time in {timeout} s")


@pytest.mark.long
def test_compare_stops_promptly_and_runs_no_more_controllers(tmp_path):
    """Ctrl-C in a terminal reaches the whole process group. Runs of 600 s (about 30 s of computing
    each on an idle machine, far past the interrupt): the two running at the interrupt save partial
    results, the two pending never start, and the old table is gone."""
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "metrics.json").write_text("{}")  # an earlier comparison's table
    names = ["pid", "bsmc", "fbsmc", "afbsmc"]
    proc = _start(["compare", "paper-sim-sine", "--set", "duration=600", "--out", str(out), "--jobs", "2"],
                  start_new_session=True)
    _wait_for_line(proc.stdout, "running", timeout=60)
    _wait_for_workers_in_their_runs(proc)
    os.killpg(proc.pid, signal.SIGINT)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 15.0, err
    line = one_line_error(subprocess.CompletedProcess([], proc.returncode, "", err), code=130)
    assert "no further controller runs" in line
    status = _compare_results(out, names)
    assert status["fbsmc"] is None and status["afbsmc"] is None, status  # never started
    assert {status["pid"], status["bsmc"]} <= {"interrupted", None}, status
    assert "interrupted" in status.values()  # the running ones saved what they had
    assert not (out / "metrics.json").exists()


@pytest.mark.long
def test_sigterm_to_compare_stops_its_workers(tmp_path):
    import psutil

    out = tmp_path / "cmp"
    names = ["pid", "bsmc", "afbsmc"]
    proc = _start(["compare", "paper-sim-sine", "--set", "duration=600", "--out", str(out), "--jobs", "2",
                   "--controllers", ",".join(names)])
    _wait_for_line(proc.stdout, "running", timeout=60)
    _wait_for_workers_in_their_runs(proc)
    workers = psutil.Process(proc.pid).children(recursive=True)
    proc.send_signal(signal.SIGTERM)  # the parent only, as `kill` does
    _, err = proc.communicate(timeout=60)
    one_line_error(subprocess.CompletedProcess([], proc.returncode, "", err), code=143)
    gone, alive = psutil.wait_procs(workers, timeout=5.0)
    assert not alive
    status = _compare_results(out, names)
    assert status["afbsmc"] is None and {status["pid"], status["bsmc"]} <= {"interrupted", None}, status
    assert "interrupted" in status.values()  # the workers got SIGTERM and saved what they had


def test_a_partial_result_without_samples_is_one_line(good, tmp_path):
    """A run stopped before its first sample saves an empty result: nothing to report or play."""
    from hydroarm.sim.result import Result

    r = load_result(good)
    Result({k: v[:0] for k, v in r.series.items()}, r.scenario_toml, "interrupted", "stopped", r.meta).save(
        tmp_path / "empty")
    for args in (["report", str(tmp_path / "empty"), "--out", str(tmp_path / "fig")],
                 ["play", str(tmp_path / "empty"), "--html", str(tmp_path / "x.html")]):
        assert "holds no samples" in one_line_error(cli(*args))
