"""Regenerate the figures and numbers of docs/identification.md from simulated bench runs.

``python tools/identification.py`` simulates the bench rehearsal of the doc: the ``excitation``
scenario on a plant whose joint-3 flow gain (×1.2), bulk modulus (×0.6), joint-2 viscous friction
(×2) and payload (7 kg) are hidden, with the bench's sensors; a held-out run of the same machine
on another path (``paper-exp-sine-5kg`` under the PID, 10 s); then ``hydroarm identify`` fits the
four parameters to the first and checks them on the second. The report lands in
``out/identification/`` and its figures in ``docs/img/identification/``. Last, a 5 s run with joint 1
held still is fitted with joint 1's friction added, which the report must call poorly identifiable.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "out" / "identification"
IMG = ROOT / "docs" / "img" / "identification"
HIDDEN = ["plant.joint3.flow_gain_scale=1.2", "plant.fluid.bulk_modulus_scale=0.6",
          "plant.joint2.viscous_friction_scale=2", "payload.masses=[7.0]"]


def _sets(items):
    return [a for s in items for a in ("--set", s)]


def main() -> int:
    from hydroarm.cli import main as cli

    shutil.rmtree(OUT, ignore_errors=True)
    runs = {"excitation": ["excitation", *_sets(HIDDEN + ["seed=4"])],
            "held-out": ["paper-exp-sine-5kg", "--controller", "pid",
                         *_sets(HIDDEN + ["duration=10", "seed=5", "sensors.velocity=measured",
                                          "sensors.angle_noise_rad=1e-4"])]}
    for name, argv in runs.items():
        if cli(["run", *argv, "--out", str(OUT / name), "--no-progress"]):
            return 1
    rc = cli(["identify", str(OUT / "excitation"), "--params", "joint3.flow_gain,bulk_modulus,joint2.viscous_friction,"
              "payload", "--payload-kg", "0", "--validate", str(OUT / "held-out"), "--out", str(OUT / "fit")])
    if rc:
        return rc
    IMG.mkdir(parents=True, exist_ok=True)
    for p in (OUT / "fit").glob("*.png"):
        shutil.copy(p, IMG / ("fit.png" if p.name.startswith("fit-") else p.name))
    # a log that does not excite a parameter: joint 1 held still (the held-out run without joint 1's sine)
    if cli(["run", "paper-exp-sine-5kg", "--controller", "pid", "--out", str(OUT / "still"), "--no-progress",
            *_sets(HIDDEN + ["duration=5", "seed=6", "reference.amplitude_deg=[0.0,20.0,20.0]",
                             "sensors.velocity=measured"])]):
        return 1
    return cli(["identify", str(OUT / "still"), "--params", "joint1.viscous_friction,joint1.coulomb_friction,"
                "joint3.flow_gain,bulk_modulus,joint2.viscous_friction,payload", "--payload-kg", "0",
                "--out", str(OUT / "still-fit")])


if __name__ == "__main__":
    sys.exit(main())
