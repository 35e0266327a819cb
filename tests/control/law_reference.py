"""An independent numpy evaluation of the BSMC law (Eq. 17–29) for the controller tests.

It uses only the public model methods (``Arm.mass_matrix``, ``coriolis_matrix``, ``gravity``;
``ArmActuators.control_terms``, ``actuator_positions``, ``actuator_forces``) and the equations
as written in the module docstring of hydroarm.control.bsmc; it shares no code with the
compiled kernel.
"""

from __future__ import annotations

import math

import numpy as np
from hydroarm.control.gains import Gains
from hydroarm.control.interface import Measurement, Reference

DT = 1e-3  # [s]
PS = 100.0e5  # [Pa] Table 4
PR = 2.0e5  # [Pa] Table 4


def random_case(rng, arm, acts):
    """A measurement inside the joint and pressure ranges and a nearby reference."""
    q = rng.uniform([-1.0, 0.0, 0.4], [1.0, 1.5, 2.4])
    qd = rng.uniform(-1.0, 1.0, 3)
    p = rng.uniform(PR + 5e5, PS - 5e5, 6)
    ref = Reference(q + rng.uniform(-0.05, 0.05, 3), qd + rng.uniform(-0.2, 0.2, 3), rng.uniform(-2, 2, 3))
    return Measurement(0.0, q, qd, p), ref


def sat(s, phi):
    if phi == 0.0:
        return 1.0 if s >= 0.0 else -1.0
    return float(np.clip(s / phi, -1.0, 1.0))


def reference_law(arm, acts, g: Gains, m: Measurement, r: Reference, K1, eta, dx3d, ups_prev, umax, d_ff=None):
    """Eq. 17–29 in numpy: dict(s1, s2, x3d, u, ups, saturated, ja) for one sample.

    K1 [N·m·s/rad] and eta [N·m] are the outer gains of the sample, dx3d the ẋ3d estimate,
    ups_prev υ2 before the sample, umax the voltage limit, d_ff the feed-forward torque.
    """
    d_ff = np.zeros(3) if d_ff is None else d_ff
    lam = np.array(g.lambda_)
    e = m.q - r.q_d
    ed = m.qd - r.qd_d
    s1 = ed + lam * e  # Eq. 17
    x2s = r.qd_d - lam * e  # Eq. 18
    x2sd = r.qdd_d - lam * ed
    M, C, G = arm.mass_matrix(m.q), arm.coriolis_matrix(m.q, m.qd), arm.gravity(m.q)
    tau_d = M @ x2sd + C @ x2s + G - K1 * s1 - eta * np.array([sat(s1[i], g.phi1[i]) for i in range(3)]) - d_ff
    _, ja = acts.actuator_positions(m.q)
    x3d = tau_d / ja  # Eq. 21
    x3 = acts.actuator_forces(m.p)
    s2 = x3 - x3d  # Eq. 24
    cross = ja * s1 if g.cross_term == "corrected" else s1
    u = np.empty(3)
    ups = np.empty(3)
    saturated = np.zeros(3, bool)
    terms_p = acts.control_terms(m.q, m.qd, m.p, np.ones(3))
    terms_n = acts.control_terms(m.q, m.qd, m.p, -np.ones(3))
    for i in range(3):
        # F1 does not depend on the branch; F2 > 0 on both
        base = dx3d[i] - terms_p.F1[i] * m.qd[i] - g.K2[i] * s2[i] - cross[i] - g.eta2[i] * sat(s2[i], g.phi2[i])
        ups_i = ups_prev[i] + DT * s2[i]
        num = base - g.Gamma[i] * ups_i
        ui = num / (terms_p.F2[i] if num >= 0 else terms_n.F2[i])  # Eq. 29
        saturated[i] = abs(ui) > umax
        if saturated[i] and g.Gamma[i] > 0 and ((ui > umax and s2[i] < 0) or (ui < -umax and s2[i] > 0)):
            # anti-windup: integrate only up to the υ2 that puts U on the limit, if within the step
            lim = math.copysign(umax, ui)
            ups_lim = (base - lim * (terms_p.F2[i] if lim > 0 else terms_n.F2[i])) / g.Gamma[i]
            if min(ups_prev[i], ups_i) <= ups_lim <= max(ups_prev[i], ups_i):
                ups_i = ups_lim
            else:
                ups_i = ups_prev[i]
        ups[i] = ups_i
        u[i] = np.clip(ui, -umax, umax)
    return dict(s1=s1, s2=s2, x3d=x3d, u=u, ups=ups, saturated=saturated, ja=ja)
