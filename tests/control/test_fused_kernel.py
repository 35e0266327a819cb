"""The compiled whole-sample path of BSMC/FBSMC/AFBSMC (control/_fused_kernel.py) against the
Python pieces it composes: the packed fuzzy bank against JointFuzzySystems, the records against
the validated constructors, and the observer state the controller hands back against a
standalone DisturbanceObserver continued from it."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control import DisturbanceObserver, load_fls1, load_fls2
from hydroarm.control._fuzzy_kernel import fls_eval, pack_fls
from hydroarm.control.afbsmc import AFBSMC
from hydroarm.control.fbsmc import FBSMC
from hydroarm.control.fuzzy import JointFuzzySystems
from hydroarm.control.gains import Gains
from hydroarm.control.interface import Command, Diagnostics, Measurement, Reference, command_from_record

from .law_reference import DT, random_case


def _banks():
    fls1, fls2 = load_fls1(), load_fls2()
    crossed = JointFuzzySystems(fls1.systems, (2, 0, 1), (1, 1, 0), source="crossed")
    return {"fls1": fls1, "fls2": fls2, "crossed": crossed}


@pytest.mark.parametrize("name", ["fls1", "fls2", "crossed"])
def test_packed_bank_equals_the_bank_at_random_inputs(name, rng):
    bank = _banks()[name]
    f, h = bank.kernel_pack
    u1 = np.array([s.input1.universe for s in bank.systems])  # (3, 2) [lo, hi] per joint
    u2 = np.array([s.input2.universe for s in bank.systems])
    for _ in range(300):  # inside the universes and up to 20 % past their edges (saturated)
        x1 = rng.uniform(u1[:, 0] - 0.2 * np.ptp(u1, axis=1), u1[:, 1] + 0.2 * np.ptp(u1, axis=1))
        x2 = rng.uniform(u2[:, 0] - 0.2 * np.ptp(u2, axis=1), u2[:, 1] + 0.2 * np.ptp(u2, axis=1))
        np.testing.assert_array_equal(fls_eval(x1, x2, f, h), bank(x1, x2))


def test_pack_rejects_an_inconsistent_bank():
    a = load_fls1().kernel_pack
    bank = load_fls1()
    with pytest.raises(ValueError, match="inconsistent"):
        pack_fls(bank._tri1, bank._uni1, bank._tri2, bank._uni2, bank._trio, bank._unio, bank.rule_index[:3],
                 bank._i1, bank._i2)
    assert a[1][0] == 3  # three joints in the header


def test_command_from_record_matches_the_validated_constructors(rng):
    rec = rng.normal(size=(8, 3))
    rec[7] = [1.0, 0.0, 1.0]
    cmd = command_from_record(rec)
    want = Command(rec[0], Diagnostics(s1=rec[1], s2=rec[2], x3d=rec[3], K1=rec[4], Km=rec[5], d_hat=rec[6],
                                       saturated=rec[7] != 0.0))
    assert type(cmd) is Command and type(cmd.diagnostics) is Diagnostics
    np.testing.assert_array_equal(cmd.u, want.u)
    for field in ("s1", "s2", "x3d", "K1", "Km", "d_hat", "saturated"):
        got, ref = getattr(cmd.diagnostics, field), getattr(want.diagnostics, field)
        assert got.dtype == ref.dtype and got.shape == (3,)
        np.testing.assert_array_equal(got, ref)
        assert not got.flags.writeable
    assert not cmd.u.flags.writeable
    before = cmd.u.copy()
    rec[:] = np.nan  # the controller reuses its buffer: the command keeps its own copy
    np.testing.assert_array_equal(cmd.u, before)


def test_fbsmc_with_crossed_fls1_pairing_uses_the_pairing(arm, acts, rng):
    crossed = _banks()["crossed"]
    ctrl = FBSMC(arm, acts, DT, Gains.preset("hydroarm"), voltage_limit=1e6, fls1=crossed)
    for _ in range(5):
        ctrl.reset()
        m, r = random_case(rng, arm, acts)
        cmd = ctrl.update(0.0, m, r)
        np.testing.assert_array_equal(cmd.diagnostics.K1, crossed(m.q - r.q_d, m.qd - r.qd_d))


@pytest.mark.parametrize("method", ["exact", "implicit"])
def test_observer_state_handed_back_continues_like_a_standalone_observer(arm, acts, rng, method):
    """After k samples, AFBSMC.observer holds the state: one more update of that observer with
    the next sample's torque gives the d̂ the controller computes for it."""
    ctrl = AFBSMC(arm, acts, DT, Gains.preset("hydroarm", {"alpha": 30.0}), observer_method=method)
    m0, r = random_case(rng, arm, acts)
    ctrl.reset()
    tau_prev = None
    for k in range(6):
        q = m0.q + 0.003 * k
        qd = m0.qd - 0.02 * k
        m = Measurement(k * DT, q, qd, m0.p + rng.uniform(-3e5, 3e5, 6))
        _, ja = acts.actuator_positions(q)
        tau = ja * acts.actuator_forces(m.p)
        if k == 5:
            obs = ctrl.observer
            assert isinstance(obs, DisturbanceObserver) and obs.method == method
            want = DisturbanceObserver(arm, 30.0, DT, method=method)
            want.set_state(obs.d_hat, obs._qd_prev, obs._M_prev, obs._n_prev)
            expected = want.update(q, qd, 0.5 * (tau + tau_prev))
        cmd = ctrl.update(k * DT, m, r)
        tau_prev = tau
    np.testing.assert_allclose(cmd.diagnostics.d_hat, expected, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ctrl.observer.d_hat, expected, rtol=1e-12, atol=1e-9)
    assert np.abs(expected).max() > 1.0


def test_reset_clears_the_observer_and_the_first_sample_starts_at_zero(arm, acts, rng):
    ctrl = AFBSMC(arm, acts, DT, Gains.preset("hydroarm"))
    m, r = random_case(rng, arm, acts)
    for k in range(4):
        ctrl.update(k * DT, m, r)
    ctrl.reset()
    assert np.all(ctrl._obs == 0.0)
    first = ctrl.update(0.0, m, Reference(r.q_d, r.qd_d, r.qdd_d))
    assert np.all(first.diagnostics.d_hat == 0.0)
