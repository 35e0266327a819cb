"""The paper's closed-form model (Appendix A: M, C, G; Appendix B: forward kinematics, J0) against
Pinocchio on the point-mass URDF, at random states within the joint limits.

Run from the repository's root::

    python examples/appendix_a_vs_pinocchio.py --states 200

Three readings of the appendix (:mod:`hydroarm.analytic`): ``"corrected"`` (one consistent
convention) equals Pinocchio to round-off; ``"printed"`` and ``"printed-signs"`` (the text as
printed, with or without its lost minus signs) do not, which is how the errata of
docs/paper-notes.md were found. ``hydroarm check-urdf urdf/hydroarm_point_mass.urdf`` prints the
same comparison for any URDF of the paper's structure.
"""

from __future__ import annotations

import argparse

import numpy as np


def worst_errors(arm, model, states: int, seed: int) -> dict[str, float]:
    """The largest |model − Pinocchio| of each term over ``states`` random (q, q̇)."""
    rng = np.random.default_rng(seed)
    worst = dict.fromkeys(("M", "C", "G", "FK", "J0"), 0.0)
    for _ in range(states):
        q = rng.uniform(arm.lower_limits, arm.upper_limits)
        v = rng.uniform(-2.0, 2.0, 3)
        pairs = {"M": (model.mass_matrix(q), arm.mass_matrix(q)),
                 "C": (model.coriolis_matrix(q, v), arm.coriolis_matrix(q, v)),
                 "G": (model.gravity(q), arm.gravity(q)),
                 "FK": (model.ee_position(q), arm.ee_position(q)),
                 "J0": (model.ee_jacobian(q), arm.ee_jacobian(q))}
        for k, (a, b) in pairs.items():
            worst[k] = max(worst[k], float(np.abs(a - b).max()))
    return worst


def main(argv=None) -> int:
    from hydroarm import load_arm
    from hydroarm.analytic import VARIANTS, PaperModel
    from hydroarm.commands.check_urdf import paper_structure

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=200, help="random states")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from hydroarm import urdf

    arm = load_arm(urdf.path("hydroarm_point_mass.urdf"))
    fitted = paper_structure(arm)  # the corrected model with this URDF's lengths and masses
    print(f"{'variant':<15}" + "".join(f"{k:>12}" for k in ("M", "C", "G", "FK", "J0")) + "   (max |error|, SI units)")
    results = {}
    for variant in VARIANTS:
        model = PaperModel(variant, m2=fitted.m2, m3=fitted.m3, l1=fitted.l1, l2=fitted.l2, l3=fitted.l3, g=fitted.g)
        results[variant] = worst_errors(arm, model, args.states, args.seed)
        print(f"{variant:<15}" + "".join(f"{results[variant][k]:12.3e}" for k in ("M", "C", "G", "FK", "J0")))
    ok = max(results["corrected"].values()) < 1e-9
    print("corrected Appendix A/B equals Pinocchio to round-off" if ok else "corrected model DIFFERS from Pinocchio")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
