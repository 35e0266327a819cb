"""``hydroarm rig``: run controllers on a rig (the NI bench, a virtual rig, the simulator).

- ``hydroarm rig virtual [--port P] [--scenario NAME]``: serve a virtual rig (the scenario's
  plant in real time) over UDP on 127.0.0.1 (protocol: docs/rig.md).
- ``hydroarm rig run RIG_TOML --scenario NAME --controller NAME [--viz]``: the real-time loop on
  the rig a TOML describes (or a shipped one: bench, virtual, sim), logged to a result folder.
- ``hydroarm rig check RIG_TOML``: validate a rig TOML and print its channel table.
- ``hydroarm rig recover LOG``: rebuild a readable result (status ``killed``) from the raw rows of
  a run whose loop and log writer were both killed (``kill -9``, power loss); ``report`` and
  ``play`` open it.

Exit codes of ``run``: 0 completed, 1 stopped by a safety limit or the watchdog, a rig fault, or more
missed deadlines than ``safety.max_missed_deadlines_pct`` (status ``degraded``),
130 SIGINT, 143 SIGTERM, 2 a user error (bad file, unknown name).
"""

from __future__ import annotations

import argparse
import sys

from hydroarm.commands._common import port_arg, positive_float_arg, rt_priority_arg

__all__ = ["add_parser", "main", "run"]


def add_parser(sub) -> None:
    p = sub.add_parser("rig", help="run controllers on the bench, a virtual rig or the simulator",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    rs = p.add_subparsers(dest="rig_command", metavar="RIG_COMMAND")

    v = rs.add_parser("virtual", help="serve a virtual rig over UDP on 127.0.0.1")
    v.add_argument("--port", type=port_arg, default=15700,
                   help="UDP port on 127.0.0.1 (default 15700; 0: any free port)")
    v.add_argument("--scenario", default="paper-exp-sine-noload",
                   help="scenario whose plant, payload and initial pose the rig simulates "
                        "(default paper-exp-sine-noload)")
    v.add_argument("--duration", type=positive_float_arg, default=None, metavar="S",
                   help="stop after S seconds (default: Ctrl-C)")
    v.add_argument("--rate", type=positive_float_arg, default=None, metavar="HZ",
                   help="rig rate (default 1 / dt_control)")
    v.add_argument("--hold-ms", type=float, default=50.0, metavar="MS",
                   help="hold the last command this long, then 0 V (default 50)")
    v.add_argument("--drop", type=float, default=0.0, metavar="P",
                   help="fault injection: drop datagrams with probability P")
    v.add_argument("--stall-ms", type=float, default=0.0, metavar="MS",
                   help="fault injection: hold states back MS ms ...")
    v.add_argument("--stall-every", type=float, default=1.0, metavar="S", help="... once every S seconds (default 1)")
    v.add_argument("--seed", type=int, default=0, help="fault injection seed")
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override (repeatable)")
    v.add_argument("--start-at-limits", action="store_true",
                   help="start at rest at the mechanical limits, like the bench "
                        "(default: the scenario's initial state)")
    v.add_argument("--rt-priority", type=rt_priority_arg, default=None, metavar="N",
                   help="run under the SCHED_FIFO real-time scheduler at priority N (1-99) where allowed")
    v.add_argument("--pacing", choices=("hybrid", "spin"), default="hybrid",
                   help="how the rig waits for its periods: hybrid (sleep, then spin the last 0.2 ms; shares "
                        "its CPU; default) or spin (keeps its CPU, as a hardware clock is never late)")
    v.add_argument("--yield-us", type=float, default=100.0, metavar="US",
                   help="spin: CPU time given back each period (default 100)")

    r = rs.add_parser("run", help="run a scenario's controller on a rig, in real time")
    r.add_argument("rig_toml", metavar="RIG_TOML", help="rig TOML file, or a shipped config: bench, virtual, sim")
    r.add_argument("--scenario", required=True, help="scenario (reference, controller gains, payload schedule)")
    r.add_argument("--controller", default=None,
                   help="controller: built-in, registered, or module:Class from the current folder "
                        "(default: the scenario's)")
    r.add_argument("--duration", type=positive_float_arg, default=None, metavar="S",
                   help="trajectory duration (default: the scenario's)")
    r.add_argument("--approach", type=float, default=None, metavar="S",
                   help="time to move from the start pose to q_d(0) "
                        "(default 2 s if they differ by > 1 deg or q_d starts moving)")
    r.add_argument("--out", default=None, metavar="DIR",
                   help="log folder (default <log.directory>/<time>-<scenario>-<controller>)")
    r.add_argument("--viz", action="store_true", help="live MeshCat view (never delays the loop)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override (repeatable)")
    r.add_argument("--rig-set", action="append", default=[], metavar="KEY=VALUE",
                   help="rig config override (repeatable)")
    r.add_argument("--rt-priority", type=rt_priority_arg, default=None, metavar="N",
                   help="run the loop under the SCHED_FIFO real-time scheduler at priority N (1-99) where allowed")

    c = rs.add_parser("check", help="validate a rig TOML and print its channels")
    c.add_argument("rig_toml", metavar="RIG_TOML", help="rig TOML file, or a shipped config")

    rc = rs.add_parser("recover", help="rebuild a readable result from the raw rows of a killed run")
    rc.add_argument("log", metavar="LOG", help="the run's log folder (holds raw/)")
    p.set_defaults(func=run, _rig_parser=p)


def _overrides(items: list[str]) -> dict:
    from hydroarm.errors import ScenarioError
    from hydroarm.schema import parse_value

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected KEY=VALUE, e.g. duration=5")
        out[key] = parse_value(value)
    return out


def _virtual(args) -> int:
    from hydroarm.rig.virtual import FaultInjection, serve_virtual

    faults = FaultInjection(drop=args.drop, stall_ms=args.stall_ms, stall_every_s=args.stall_every, seed=args.seed)
    serve_virtual(args.port, args.scenario, args.duration, rate_hz=args.rate, hold_ms=args.hold_ms, faults=faults,
                  overrides=_overrides(args.set), start_at_limits=args.start_at_limits, rt_priority=args.rt_priority,
                  pacing=args.pacing, yield_us=args.yield_us, announce=lambda s: print(s, flush=True))
    return 0


def _run(args) -> int:
    from hydroarm.rig.runner import run_rig

    report = run_rig(args.rig_toml, args.scenario, args.controller, duration=args.duration, approach_s=args.approach,
                     out=args.out, viz=args.viz, overrides=_overrides(args.set), rig_overrides=_overrides(args.rig_set),
                     rt_priority=args.rt_priority,
                     announce=lambda s: print(s, flush=True))
    print(report.summary(), flush=True)
    if report.status == "completed":
        return 0
    if report.reason.startswith("SIGINT"):
        return 130
    if report.reason.startswith("SIGTERM"):
        return 143
    return 1


def _check(args) -> int:
    from hydroarm.rig.config import load_rig_config

    cfg = load_rig_config(args.rig_toml)
    print(f"rig {cfg.name!r} ({cfg.kind}) at {cfg.rate_hz:g} [Hz]: {cfg.description}")
    if cfg.kind == "nidaq":
        n = cfg.nidaq
        print(f"device {n.device}, timing {n.timing}")
        print(f"{'joint':<6}{'valve AO':<10}{'AO = offset + scale*u [V]':<30}{'clamp [V]':<16}{'encoder':<9}"
              f"{'counts/rev':>11}{'dir':>5}{'zero at [deg]':>15}")
        for j, (v, e) in enumerate(zip(n.valves, n.encoders, strict=True), start=1):
            print(f"{j:<6}{v.channel:<10}{f'{v.offset_v:+.3g} + {v.scale:.4g}*u':<30}"
                  f"{f'[{v.ao_min_v:g}, {v.ao_max_v:g}]':<16}{e.counter:<9}{e.counts_per_rev:>11}{e.direction:>5}"
                  f"{e.limit_angle_deg:>15.2f}")
        for i, pc in enumerate(n.pressures):
            print(f"pressure {('P1', 'P2')[i % 2]}_{i // 2 + 1}: {pc.channel} ({pc.terminal}, "
                  f"{pc.min_v:g}..{pc.max_v:g} [V]) "
                  f"p = {pc.offset_bar:g} + {pc.bar_per_volt:g}*v [bar]")
        if not n.pressures:
            print(f"no pressure sensors: chambers reported at {n.unsensed_pressure_bar:g} [bar]")
    elif cfg.kind == "udp":
        print(f"virtual rig at udp://{cfg.udp.host}:{cfg.udp.port}")
    pc = cfg.pacing
    how = {"sleep": "sleep to each deadline", "hybrid": f"sleep, then spin the last {pc.spin_ms:g} [ms]",
           "spin": f"a core of its own (CPU {'last' if pc.cpu < 0 else pc.cpu}, SCHED_FIFO "
                   f"{pc.rt_priority or 'off'}, memory lock {'on' if pc.lock_memory else 'off'}, gives back "
                   f"{pc.yield_us:g} [us] a period)"}[pc.mode]
    print(f"pacing: {pc.mode}: {how}")
    s = cfg.safety
    print(f"safety: soft limits {list(s.soft_lower_deg)}..{list(s.soft_upper_deg)} [deg], velocity "
          f"{list(s.velocity_limit_rad_s)} [rad/s], pressure {s.pressure_limit_bar:g} [bar], tracking "
          f"{list(s.tracking_error_limit_deg)} [deg], ±{s.voltage_limit_v:g} [V], slew {s.slew_limit_v_per_s:g} [V/s], "
          f"watchdog {s.watchdog_periods} periods (grace {s.watchdog_grace_s:g} [s])")
    return 0


def _recover(args) -> int:
    from pathlib import Path

    from hydroarm.errors import ScenarioError
    from hydroarm.rig.logger import recover_log

    d = Path(args.log)
    if not d.is_dir():
        raise ScenarioError(f"{args.log!r} is not a folder")
    n = recover_log(d)
    print(f"recovered {n} samples into {d} (status killed): hydroarm report {d} / hydroarm play {d} open it")
    return 0


def run(args: argparse.Namespace) -> int:
    cmd = getattr(args, "rig_command", None)
    if cmd == "virtual":
        return _virtual(args)
    if cmd == "run":
        return _run(args)
    if cmd == "check":
        return _check(args)
    if cmd == "recover":
        return _recover(args)
    args._rig_parser.print_help()
    return 2


def main(argv: list[str] | None = None) -> int:
    """``hydroarm rig …`` on its own (before the command is wired into :mod:`hydroarm.cli`),
    with the CLI's error handling: a HydroarmError is one line on stderr and exit code 2."""
    from hydroarm.errors import HydroarmError

    parser = argparse.ArgumentParser(prog="hydroarm")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_parser(sub)
    from hydroarm.commands._common import add_cwd_to_path

    add_cwd_to_path()
    args = parser.parse_args(["rig", *(sys.argv[1:] if argv is None else argv)])
    try:
        return int(args.func(args) or 0)
    except HydroarmError as exc:
        print(f"hydroarm rig: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hydroarm rig: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
