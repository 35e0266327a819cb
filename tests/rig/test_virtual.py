"""The virtual rig in another process over loopback (Must-show 2, short), and the faults of
Must-show 3: the rig killed mid-run, dropped and delayed datagrams, the watchdog bound, a client
that stops sending. Every socket is on 127.0.0.1 and every wait is bounded."""

import re
import select
import socket
import threading
import time

import numpy as np
import pytest

from hydroarm.errors import RigError
from hydroarm.rig import UdpRig, build_rig_controller, reference_table, run_loop
from hydroarm.rig import protocol as P
from hydroarm.sim import load_result, load_scenario

from .helpers import EXP, VirtualRigProcess, loose_limits


@pytest.fixture(scope="module")
def exp():
    return load_scenario(EXP)


def _run(exp, port, seconds, tmp_path, limits=None, controller="fbsmc"):
    rig = UdpRig(port=port, connect_timeout=20.0)
    ctrl = build_rig_controller(exp, controller, 1000.0)
    with rig:
        q0 = rig.read().q
        from hydroarm.arm import load_arm

        ref = reference_table(exp.reference, 1000.0, seconds, load_arm(), q0)
        rep = run_loop(rig, ctrl, ref, duration=seconds, limits=limits or loose_limits(), log_dir=tmp_path / "log",
                       scenario=exp)
    return rig, rep


def _counters(text: str) -> dict:
    line = [s for s in text.splitlines() if "stopped (" in s][-1]
    return {k: float(v) for k, v in re.findall(r"(\w+) (-?[\d.]+)", line.split("): ", 1)[1])}


@pytest.mark.wallclock
def test_loop_over_loopback_tracks_and_reports_timing(exp, tmp_path):
    with VirtualRigProcess(duration=40) as vr:
        rig, rep = _run(exp, vr.port, 3.0, tmp_path)
        # after the run the rig is at 0 V: a fresh client sees the safe command applied
        flags, applied = _probe(vr.port)
        counters = _counters(vr.stop())
    print(rep.summary())
    assert rep.status == "completed", rep.reason
    assert rep.samples >= 0.6 * 3000 and rep.clock == "wall" and rep.paced  # (a loaded machine skips periods)
    t = rep.timing
    assert 0 < t["compute_p50_us"] <= t["compute_p99_us"] <= t["compute_max_us"]
    assert 0.0 <= t["missed_deadlines_pct"] < 100.0 and t["periods"] == rep.periods
    assert rep.rig["states_received"] >= 0.9 * rep.samples
    assert max(rep.tracking["rmse_deg"]) < 1.5, rep.tracking  # simulator: 0.17, 0.19, 0.45 [deg]
    log = load_result(tmp_path / "log")
    assert log.status == "completed" and len(log) == rep.samples
    assert np.array_equal(applied, [0.0, 0.0, 0.0]) and flags & P.FLAG_HOLD_EXPIRED
    assert counters["byes"] == 1 and counters["commands"] >= rep.samples * 0.9


def _probe(port, n=20):
    """HELLO as a new client; (flags, applied command) of the n-th STATE (bounded waits)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.connect(("127.0.0.1", port))
    try:
        s.send(P.encode_hello(1))
        seen, end = 0, time.monotonic() + 5.0
        while time.monotonic() < end:
            r, _, _ = select.select([s], [], [], 0.5)
            if not r:
                continue
            kind, flags, _, body = P.decode(s.recv(256))
            if kind == P.STATE:
                seen += 1
                if seen >= n:
                    return flags, body[4]
        raise AssertionError("no STATE from the virtual rig")
    finally:
        s.close()


def test_rig_killed_mid_run_stops_with_a_clear_reason(exp, tmp_path):
    vr = VirtualRigProcess(duration=40)
    killed_at = []

    def kill():
        killed_at.append(time.perf_counter())
        vr.kill()

    timer = threading.Timer(1.5, kill)
    try:
        timer.start()
        rig, rep = _run(exp, vr.port, 10.0, tmp_path)
    finally:
        timer.cancel()
        if vr.proc.poll() is None:
            vr.kill()
    print(rep.summary())
    assert rep.status in ("fault", "stopped")
    assert re.search(r"virtual rig at 127\.0\.0\.1:\d+ is gone|no fresh measurement", rep.reason), rep.reason
    assert rep.samples < 6000  # it did not run on for long after the kill
    assert not rig.is_open and "safe_stop_error" in rep.rig  # the 0 V command was tried; the rig is gone
    log = load_result(tmp_path / "log")
    assert log.status == rep.status and log.message == rep.reason and len(log) == rep.samples


def test_dropped_and_delayed_datagrams_are_ridden_out_and_reported(exp, tmp_path):
    with VirtualRigProcess("--drop", "0.05", "--stall-ms", "20", "--stall-every", "0.5", "--seed", "3",
                           duration=40) as vr:
        # the watchdog bound is loose on purpose: this shared VM itself stalls for up to ~80 ms
        # (rig.machine.bare_late_max_us); the bound's own behaviour is the next test's
        rig, rep = _run(exp, vr.port, 3.0, tmp_path, limits=loose_limits(watchdog_periods=400))
        counters = _counters(vr.stop())
    print(rep.summary(), counters)
    assert rep.status == "completed", rep.reason
    assert rep.rig["states_lost"] > 40  # 5 % of ~3000 states dropped on the way out
    assert counters["dropped_in"] > 40 and counters["stalls"] >= 4  # commands dropped too; 20 ms stalls
    assert rep.watchdog["max_consecutive_stale"] >= 15  # the 20 ms stalls, seen as stale reads
    assert max(rep.tracking["rmse_deg"]) < 2.0, rep.tracking


def test_the_watchdog_bound_stops_the_loop_safely(exp, tmp_path):
    with VirtualRigProcess("--stall-ms", "20", "--stall-every", "0.5", duration=40) as vr:
        rig, rep = _run(exp, vr.port, 5.0, tmp_path, limits=loose_limits(watchdog_periods=10))
        flags, applied = _probe(vr.port)
    assert rep.status == "stopped"
    # the bound is 10 stale periods; periods the loop skipped inside the run count too, so a stall
    # of this loaded machine at the 10th can take the count past it
    m = re.match(r"watchdog: (no fresh measurement for (\d+) periods|the loop stalled)", rep.reason)
    assert m and (m.group(2) is None or 10 <= int(m.group(2)) < 30), rep.reason
    assert rep.samples < 1500 and rep.safe
    assert load_result(tmp_path / "log").message == rep.reason
    assert np.array_equal(applied, [0.0, 0.0, 0.0])


def test_virtual_rig_goes_to_the_safe_command_when_commands_stop():
    # a 250 ms hold: this shared VM stalls processes for up to ~80 ms, which a 50 ms hold (the
    # default) would turn into spurious expiries while the test is still sending
    with VirtualRigProcess("--hold-ms", "250", duration=20) as vr:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.connect(("127.0.0.1", vr.port))
        s.setblocking(False)
        s.send(P.encode_hello(1))
        applied, t_stop, seq = [], None, 1
        start = time.monotonic()
        while time.monotonic() - start < 1.4:  # 0.6 s of commands, then silence
            now = time.monotonic() - start
            if now < 0.6:
                seq += 1
                s.send(P.encode_command(seq, [0.5, 0.0, 0.0]))
            elif t_stop is None:
                t_stop = now
            r, _, _ = select.select([s], [], [], 1e-3)
            while r:
                try:
                    kind, flags, _, body = P.decode(s.recv(256))
                except BlockingIOError:
                    break
                if kind == P.STATE:
                    applied.append((now, body[4][0], flags))
            time.sleep(5e-4)
        s.close()
    during = [a for t, a, f in applied if 0.1 < t < 0.59]
    after = [(a, f) for t, a, f in applied if t > t_stop + 0.45]
    held = [a for t, a, f in applied if t_stop + 0.01 < t < t_stop + 0.15]
    assert during and all(a == 0.5 for a in during)
    assert held and all(a == 0.5 for a in held)  # held for the bounded time ...
    assert after and all(a == 0.0 and f & P.FLAG_HOLD_EXPIRED for a, f in after)  # ... then 0 V by itself


def test_no_rig_answering_is_one_clear_error():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    t0 = time.monotonic()
    with pytest.raises(RigError, match=rf"no virtual rig answers on 127\.0\.0\.1:{port} within 0\.5 \[s\]"):
        UdpRig(port=port, connect_timeout=0.5).open()
    assert time.monotonic() - t0 < 3.0


def test_only_loopback_addresses():
    with pytest.raises(RigError, match="loopback only"):
        UdpRig("192.0.2.1", 15700)  # refused before any socket exists


@pytest.mark.wallclock
def test_the_shipped_virtual_rig_file_reads_fresh_states(exp, tmp_path):
    """The shipped file's pacing and read (spin, polling until 0.3 ms before the next deadline)
    against the virtual rig: a stale read only when a state really did not come."""
    from dataclasses import replace

    from hydroarm.arm import load_arm
    from hydroarm.rig import load_rig_config

    cfg = load_rig_config("virtual")
    with VirtualRigProcess("--rt-priority", "40", "--pacing", "spin", duration=40) as vr:  # as the bench runs it
        rig = UdpRig.from_section(replace(cfg.udp, port=vr.port, connect_timeout_s=20.0))
        with rig:
            ref = reference_table(exp.reference, 1000.0, 3.0, load_arm(), rig.read().q)
            rep = run_loop(rig, build_rig_controller(exp, "fbsmc", 1000.0), ref, duration=3.0,
                           limits=loose_limits(), pacing=cfg.pacing.to_pacing())
    print(rep.summary())
    assert rep.status == "completed", rep.reason
    assert rep.watchdog["stale_reads"] <= 0.02 * rep.samples and rep.timing["missed_deadlines_pct"] < 2.0


def test_a_spin_paced_virtual_rig_keeps_its_periods_and_says_how_it_ran():
    """``pacing = "spin"``: every period served, one state per period to a client, the pacing
    and any note in the counters; a yield too small for real-time throttling is named there."""
    from hydroarm.rig import VirtualRig
    from hydroarm.rig.timing import yield_shortfall

    exp = load_scenario(EXP)
    with VirtualRig(exp, port=0) as vr:
        stop = threading.Event()
        out = {}
        th = threading.Thread(target=lambda: out.update(vr.serve(1.0, stop, pacing="spin", yield_s=1.5e-4)))
        th.start()
        try:
            c = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            c.bind(("127.0.0.1", 0))
            c.connect(("127.0.0.1", vr.port))
            c.send(P.encode_hello(1))
            states, end = 0, time.monotonic() + 5.0
            while time.monotonic() < end and th.is_alive():
                r, _, _ = select.select([c], [], [], 0.2)
                if r and P.decode(c.recv(256))[0] == P.STATE:
                    states += 1
            c.close()
        finally:
            stop.set()
            th.join(timeout=10)
    assert not th.is_alive()
    assert out["periods"] == 1000 and out["pacing"] == "spin (yield 150 [us])"
    assert out["states_sent"] >= 500 and states >= 0.9 * out["states_sent"]  # a state a period (a VM stall skips some)
    assert out["notes"] == "none"
    assert out["cpu_s"] > 0.7 * out["wall_s"]  # it spun (a hybrid rig: 40-50 %, sleeping the rest)
    with VirtualRig(exp, port=0) as vr:
        with pytest.raises(Exception, match="virtual rig pacing 'fast' is not one of hybrid, spin"):
            vr.serve(0.1, pacing="fast")
        with pytest.raises(Exception, match=r"virtual rig yield must be in \[0, 500\] \[us\]"):
            vr.serve(0.1, pacing="spin", yield_s=6e-4)
        st = {}  # under SCHED_FIFO in a thread of its own: the scheduler ends with the thread
        th = threading.Thread(target=lambda: st.update(vr.serve(0.05, pacing="spin", yield_s=1e-5, rt_priority=10)))
        th.start()
        th.join(timeout=10)
    fifo = st["scheduler"].startswith("SCHED_FIFO")
    short = yield_shortfall(1e-5, 1e-3) is not None
    assert ("--yield-us = 10 gives back 1.0 %" in st["notes"]) == (fifo and short), st
