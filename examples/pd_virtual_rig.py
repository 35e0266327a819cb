"""The same PD (examples/custom_pd.py) against the virtual rig: a simulated bench in another
process, in real time over UDP, through the same loop, safety monitor and log as the NI bench.

Run from the repository's root::

    python examples/pd_virtual_rig.py --duration 3

It starts ``hydroarm rig virtual --port 0`` (the scenario's plant, paced to the wall clock, on
127.0.0.1), runs :func:`hydroarm.rig.run_rig` with a :class:`JointPD` object, prints the loop's
report and stops the rig. The controller sees what a bench gives: encoder angles, a velocity
estimated from them, pressures. The command line does the same with
``hydroarm rig virtual &`` and ``hydroarm rig run virtual --scenario paper-exp-sine-noload
--controller examples.custom_pd:JointPD``.
"""

from __future__ import annotations

import argparse
import re
import select
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # `examples` importable when run as a script

from examples.custom_pd import JointPD


def start_virtual_rig(scenario: str, seconds: float) -> tuple[subprocess.Popen, int]:
    """``hydroarm rig virtual`` on a free port for ``seconds``; returns the process and its port."""
    proc = subprocess.Popen([sys.executable, "-m", "hydroarm.cli", "rig", "virtual", "--port", "0",
                             "--scenario", scenario, "--duration", f"{seconds:g}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], 120.0)
    line = proc.stdout.readline() if ready else ""
    found = re.search(r"udp://127\.0\.0\.1:(\d+)", line)
    if not found:
        proc.kill()
        raise RuntimeError(f"the virtual rig did not start: {line!r} {proc.communicate(timeout=10)}")
    return proc, int(found.group(1))


def main(argv=None) -> int:
    from hydroarm.rig import run_rig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-exp-sine-noload")
    ap.add_argument("--duration", type=float, default=3.0, help="trajectory [s] (after a 2 s approach)")
    ap.add_argument("--out", default=None, help="log folder (default out/rig/<time>-...)")
    ap.add_argument("--max-missed-pct", type=float, default=None, metavar="PCT",
                    help="share of missed deadlines [%%] past which the run ends degraded (default the rig "
                         "file's safety.max_missed_deadlines_pct)")
    args = ap.parse_args(argv)

    proc, port = start_virtual_rig(args.scenario, args.duration + 30.0)
    try:
        rig = {"udp.port": port}
        if args.max_missed_pct is not None:
            rig["safety.max_missed_deadlines_pct"] = args.max_missed_pct
        report = run_rig("virtual", args.scenario, JointPD(1e-3), duration=args.duration, out=args.out,
                         rig_overrides=rig)
    finally:
        proc.terminate()
        proc.communicate(timeout=15)
    print(report.summary())
    return 0 if report.completed else 1


if __name__ == "__main__":
    raise SystemExit(main())
