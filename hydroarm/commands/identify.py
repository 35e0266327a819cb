"""``hydroarm identify LOG [LOG ...] --params ...``: fit a machine's parameters to logged runs.

Replays each log's valve commands through the compiled plant in short segments started from the
measured state (multiple shooting), fits the named parameters with scipy's bounded least squares,
and writes the fitted hydraulics file, a report (Markdown, JSON) and figures; ``--validate LOG``
also compares the nominal and fitted machines on runs left out of the fit (docs/identification.md).
"""

from __future__ import annotations

from pathlib import Path

from hydroarm.commands._common import positive_float_arg, writable_dir
from hydroarm.errors import ScenarioError


def add_parser(sub) -> None:
    p = sub.add_parser("identify", help="fit hydraulic parameters and the payload to logged runs",
                       description=__doc__)
    p.add_argument("logs", nargs="+", metavar="LOG", help="result folders (hydroarm run, or a rig log)")
    p.add_argument("--params", required=True, metavar="NAMES",
                   help="comma-separated parameters: [jointN.]FIELD (FIELD: flow_gain, leakage, external_leakage_1, "
                        "external_leakage_2, viscous_friction, coulomb_friction, dead_volume_1, dead_volume_2; no "
                        "joint: all three), bulk_modulus, payload_kg")
    p.add_argument("--hydraulics", metavar="FILE",
                   help="the nominal machine the fit starts from (default: the first log's controller machine)")
    p.add_argument("--urdf", metavar="PATH", help="the arm (default: the first log's controller URDF)")
    p.add_argument("--payload-kg", type=float, default=None, metavar="KG",
                   help="payload_kg's starting value [kg] (default: the first log's declared payload)")
    p.add_argument("--signals", default="q,qd,p", help="signals compared: q, qd, p (default q,qd,p)")
    p.add_argument("--segment", type=positive_float_arg, default=0.25, metavar="S",
                   help="multiple-shooting segment length [s] (default 0.25)")
    p.add_argument("--warm-segment", type=float, default=None, metavar="S",
                   help="first-stage segment length [s] (default: --segment / 5; 0: a single stage)")
    p.add_argument("--dt-plant", type=positive_float_arg, default=None, metavar="S",
                   help="replay RK4 step [s] (default: half the control period)")
    p.add_argument("--smooth", type=int, default=9, metavar="N",
                   help="odd Savitzky-Golay window [samples] for each segment's start state (0: raw; default 9)")
    p.add_argument("--bounds", action="append", default=[], metavar="NAME=LO:HI",
                   help="bounds of a parameter in its unit (repeatable; default nominal/10 .. 10 nominal)")
    p.add_argument("--scale", action="append", default=[], metavar="SIGNAL=VALUE",
                   help="one residual unit of a signal, e.g. --scale p=5e4 [Pa] (default: q 0.314 mrad, "
                        "qd 1e-3 rad/s, p 2e4 Pa)")
    p.add_argument("--ci-threshold", type=positive_float_arg, default=0.1, metavar="R",
                   help="relative 95 %% half-width above which a parameter is reported poorly identifiable (0.1)")
    p.add_argument("--keep-unidentifiable", action="store_true",
                   help="write poorly identifiable parameters' fitted values too (default: their nominal values)")
    p.add_argument("--validate", action="append", default=[], metavar="LOG",
                   help="held-out log: compare nominal and fitted machines on it (repeatable)")
    p.add_argument("--max-nfev", type=int, default=None, metavar="N", help="most least-squares steps")
    p.add_argument("--out", metavar="DIR", help="output folder (default: out/identify/<first log>)")
    p.set_defaults(func=run)


def _pairs(items, what: str, example: str) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ScenarioError(f"--{what} {item!r}: expected {example}")
        out[key.strip()] = value.strip()
    return out


def _bounds(items) -> dict:
    out = {}
    for key, value in _pairs(items, "bounds", "NAME=LO:HI, e.g. joint3.flow_gain=1e-8:1e-7").items():
        a, sep, b = value.partition(":")
        try:
            out[key] = (float(a), float(b))
        except ValueError:
            raise ScenarioError(f"--bounds {key}={value}: expected LO:HI, two numbers") from None
        if not sep:
            raise ScenarioError(f"--bounds {key}={value}: expected LO:HI, two numbers")
    return out


def _scales(items) -> dict:
    from hydroarm.identify.fit import SIGNALS

    out = {}
    for key, value in _pairs(items, "scale", "SIGNAL=VALUE, e.g. p=5e4").items():
        if key not in SIGNALS:
            raise ScenarioError(f"--scale {key}: unknown signal; signals: {', '.join(SIGNALS)}")
        try:
            v = float(value)
        except ValueError:
            v = float("nan")
        if not v > 0.0 or v == float("inf"):
            raise ScenarioError(f"--scale {key}={value}: expected a finite number > 0 [{SIGNALS[key][1]}]")
        out[key] = v
    return out


def _warm(args):
    w = args.warm_segment
    if w is None:
        return -1.0  # the default fraction of --segment
    if not (0.0 <= w < float("inf")):
        raise ScenarioError(f"--warm-segment: expected a duration >= 0 [s], got {w:g}")
    return None if w == 0.0 else w


def run(args) -> int:
    from hydroarm.actuators.hydraulics import load_hydraulics
    from hydroarm.arm import load_arm
    from hydroarm.identify import identify, parse_params, read_log, validate
    from hydroarm.identify.params import expand_names
    from hydroarm.identify.report import write_report
    from hydroarm.sim.machine import controller_machine, hydraulics_for, resolve_urdf

    if args.smooth < 0 or (args.smooth > 2 and args.smooth % 2 == 0):
        raise ScenarioError(f"--smooth: expected 0 or an odd window >= 3 [samples], got {args.smooth}")
    if args.max_nfev is not None and args.max_nfev < 1:
        raise ScenarioError(f"--max-nfev: expected a positive count, got {args.max_nfev}")
    signals = tuple(s.strip() for s in args.signals.split(",") if s.strip())
    logs = [read_log(d) for d in args.logs]
    held = [read_log(d) for d in args.validate]
    sc = logs[0].scenario
    urdf = args.urdf or sc.controller.urdf
    arm = load_arm(resolve_urdf(urdf))
    if args.hydraulics:
        path, _ = hydraulics_for(urdf, args.hydraulics)
        nominal = load_hydraulics(path)
        source = str(path)
    else:
        nominal = controller_machine(sc, with_arm=False).hydraulics
        source = f"the controller machine of {args.logs[0]}"
    bounds = _bounds(args.bounds)
    canon = {}
    for k, v in bounds.items():
        names = expand_names(k)
        if len(names) != 1:
            raise ScenarioError(f"--bounds {k}: name one parameter (e.g. joint3.flow_gain), not a group")
        canon[names[0]] = v
    if args.payload_kg is not None and not 0.0 <= args.payload_kg < float("inf"):
        raise ScenarioError(f"--payload-kg: expected a finite mass >= 0 [kg], got {args.payload_kg:g}")
    start_kg = float(logs[0].payload_kg[0]) if args.payload_kg is None else args.payload_kg
    specs = parse_params(args.params, nominal, start_kg, canon)
    fit = identify(logs, arm, nominal, specs, signals=signals, scales=_scales(args.scale), segment_s=args.segment,
                   dt_plant=args.dt_plant, smooth=args.smooth, ci_threshold=args.ci_threshold,
                   max_nfev=args.max_nfev, warm_segment_s=_warm(args),
                   keep_poor=args.keep_unidentifiable)
    validation = validate(fit, held, arm, nominal, dt_plant=args.dt_plant) if held else None
    out = writable_dir(args.out or Path("out") / "identify" / Path(args.logs[0]).resolve().name)
    paths = write_report(fit, out, validation, header=[f"nominal machine: {source}", f"arm: {urdf}"])
    print(paths["markdown"].read_text())
    print(f"nominal machine: {source}")
    print(f"fitted machine: {paths['hydraulics']} (use it with --set plant.hydraulics={paths['hydraulics']})")
    print(f"report: {out} ({sum(1 for k in paths if k.startswith('figure'))} figures)")
    return 0
