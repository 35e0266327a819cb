"""Gains: the presets hold the paper's numbers, overrides are validated, the sampled-loop bound."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hydroarm.control import load_fls1
from hydroarm.control.gains import GAIN_KEYS, GAIN_PRESETS, Gains, inner_loop_spectral_radius

from hydroarm.errors import ParameterError


def test_paper_sim_preset_is_section_4_as_printed():
    g = Gains.preset("paper-sim")
    assert g.lambda_ == (60.0, 60.0, 50.0)
    assert g.K2 == (1e3, 1e3, 5e4)
    assert g.Gamma == (2e6, 2e6, 2e7)
    assert g.eta2 == (1e4, 1e4, 1e5)  # η21 chosen = η22 (not printed)
    assert g.phi1 == g.phi2 == (0.0, 0.0, 0.0)  # sign() as printed
    assert g.eta_ratio == 1e-3  # η = K1 / 1000
    assert g.d_hat_feedforward == 0.0  # Eq. 35 uses d̂ only through Km
    assert g.cross_term == "corrected"


def test_paper_exp_preset_is_section_5():
    g = Gains.preset("paper-exp")
    assert g.lambda_ == (35.0, 30.0, 25.0)
    assert g.K1 == (40.0, 40.0, 40.0)
    assert g.eta == (1.8, 1.8, 1.0)


def test_fixed_k1_of_paper_sim_is_fls1_at_zero_error():
    """The plain BSMC's K1 (not printed) is the FLS 1 output at e = ė = 0 (Table 1 cell Z/Z)."""
    fls1 = load_fls1()
    k1 = fls1(np.zeros(3), np.zeros(3))
    g = Gains.preset("paper-sim")
    np.testing.assert_allclose(g.K1, k1, rtol=1e-12)
    np.testing.assert_allclose(g.eta, k1 / 1000.0, rtol=1e-12)


def test_presets_are_frozen_and_named():
    assert set(GAIN_PRESETS) == {"paper-sim", "paper-exp", "hydroarm"}
    with pytest.raises(dataclasses.FrozenInstanceError):
        GAIN_PRESETS["hydroarm"].K2 = (1.0, 1.0, 1.0)  # type: ignore[misc]


def test_every_gain_is_overridable_by_its_key():
    base = Gains.preset("hydroarm")
    for key, value in base.to_dict().items():
        if isinstance(value, list):
            new = [v * 2.0 + 1.0 for v in value]
        elif isinstance(value, str):
            new = "printed" if value == "corrected" else "corrected"
        elif key == "d_hat_feedforward":
            new = 0.5
        else:
            new = value * 2.0 + 1.0
        g = base.override({key: new})
        assert g.to_dict()[key] == new, key
    assert set(base.to_dict()) == set(GAIN_KEYS)


def test_override_with_lists_and_scalars():
    g = Gains.preset("paper-sim", {"lambda": [30, 30, 20], "K2": 400, "xd_cutoff_hz": math.inf})
    assert g.lambda_ == (30.0, 30.0, 20.0)
    assert g.K2 == (400.0, 400.0, 400.0)
    assert g.xd_cutoff_hz == math.inf
    assert Gains.preset("paper-sim").lambda_ == (60.0, 60.0, 50.0)  # the preset is unchanged


def test_unknown_gain_is_rejected_listing_the_valid_ones():
    with pytest.raises(ParameterError) as exc:
        Gains.preset("paper-sim", {"lamda": [1, 2, 3]})
    msg = str(exc.value)
    assert "'lamda'" in msg
    for key in GAIN_KEYS:
        assert key in msg


def test_unknown_preset_lists_presets():
    with pytest.raises(ParameterError, match="paper-sim, paper-exp, hydroarm"):
        Gains.preset("paper")


@pytest.mark.parametrize("key, value, match", [
    ("lambda", [60, -1, 50], r"^gains.lambda\[1\] \(joint 2\): must be > 0 \[1/s\], got -1$"),
    ("lambda", [60, 0, 50], r"gains.lambda\[1\] \(joint 2\).*got 0$"),
    ("K1", [1, 2], r"gains.K1: expected 3 numbers.*\[1, 2\]"),
    ("K2", [1, 2, float("nan")], r"gains.K2\[2\] \(joint 3\): must be finite, got nan"),
    ("Gamma", [1, 2, -3], r"gains.Gamma\[2\].*>= 0 \[1/s²\], got -3"),
    ("eta2", [1, 2, -3], r"gains.eta2\[2\] \(joint 3\): must be >= 0 \[N/s\], got -3"),  # the cylinder's unit
    ("phi2", [-1, 1, 1], r"gains.phi2\[0\] \(joint 1\): must be >= 0 \[N·m\], got -1"),
    ("eta2", "big", r"gains.eta2: expected 3 numbers"),
    ("phi2", [True, 1, 1], r"gains.phi2\[0\]"),
    ("K2", [1, 2, math.inf], r"gains.K2\[2\].*finite.*inf"),
    ("alpha", 0.0, r"gains.alpha: must be > 0 \[kg·m²/s\], got 0"),
    ("alpha", "40", r"gains.alpha: expected a number, got '40'"),
    ("xd_cutoff_hz", -5, r"gains.xd_cutoff_hz.*> 0 \[Hz\], got -5"),
    ("xd_cutoff_hz", -math.inf, r"gains.xd_cutoff_hz: must be finite, got -inf"),
    ("d_hat_feedforward", 1.5, r"gains.d_hat_feedforward: must be <= 1.*1.5"),
    ("cross_term", "both", r"gains.cross_term: 'both' is not one of"),
    ("kp", [1, 1, -1], r"gains.kp\[2\].*>= 0 \[V/rad\], got -1"),
])
def test_bad_values_raise_naming_the_gain_and_value(key, value, match):
    with pytest.raises(ParameterError, match=match) as info:
        Gains.preset("hydroarm", {key: value})
    assert "\n" not in str(info.value)


def test_direct_construction_is_validated_and_normalised_like_overrides():
    """A Gains built in Python goes through the same checks as one built from a dict."""
    g = dataclasses.replace(GAIN_PRESETS["hydroarm"], K2=np.array([100, 200, 300]), kp=5)
    assert g.K2 == (100.0, 200.0, 300.0) and all(type(x) is float for x in g.K2)
    assert g.kp == (5.0, 5.0, 5.0)
    with pytest.raises(ParameterError, match=r"^gains.K1\[2\] \(joint 3\): must be > 0 \[N·m·s/rad\], got 0$"):
        dataclasses.replace(GAIN_PRESETS["hydroarm"], K1=(1.0, 1.0, 0.0))


def test_k1_unit_is_the_same_in_the_gains_the_log_and_the_fuzzy_files():
    """K1 multiplies s1 [rad/s] in a joint torque (Eq. 21), so it is N·m·s/rad; Km adds to it (Eq. 35)."""
    import tomllib

    from hydroarm.control.fuzzy import FLS1_PATH, FLS2_PATH

    from hydroarm.sim.result import SERIES

    def norm(u):
        return u.replace("·", "*")

    k1_unit = norm(next(f for f in dataclasses.fields(Gains) if f.name == "K1").metadata["unit"])
    assert k1_unit == "N*m*s/rad"
    assert norm(SERIES["K1"][1]) == norm(SERIES["Km"][1]) == k1_unit
    for path in (FLS1_PATH, FLS2_PATH):
        assert norm(tomllib.loads(path.read_text())["output"]["unit"]) == k1_unit, path


def test_gains_must_be_a_mapping():
    with pytest.raises(ParameterError, match="dict"):
        Gains.preset("hydroarm", [("K2", 1.0)])  # type: ignore[arg-type]


def _radius_by_eig(K2, Gamma, dt, eta2=0.0, phi2=0.0):
    """Independent: eigenvalues of the 2×2 update of (s2_k, υ2_{k−1}) written out as a matrix."""
    K = K2 + (eta2 / phi2 if phi2 else 0.0)
    A = np.array([[1.0 - K * dt - Gamma * dt * dt, -Gamma * dt], [dt, 1.0]])
    return max(abs(np.linalg.eigvals(A)))


@pytest.mark.parametrize("K2, Gamma, dt, eta2, phi2", [
    (1e3, 2e6, 1e-3, 0.0, 0.0), (5e4, 2e7, 1e-3, 0.0, 0.0), (5e4, 2e7, 1e-4, 0.0, 0.0),
    (300.0, 2e4, 1e-3, 1e4, 40.0), (300.0, 2e4, 1e-3, 1e5, 400.0), (1e3, 2e6, 1e-4, 1e4, 40.0),
])
def test_spectral_radius_equals_the_eigenvalues_of_the_update(K2, Gamma, dt, eta2, phi2):
    assert inner_loop_spectral_radius(K2, Gamma, dt, eta2, phi2) == pytest.approx(
        _radius_by_eig(K2, Gamma, dt, eta2, phi2), rel=1e-9)


def test_spectral_radius_matches_iterating_the_recurrence():
    """The closed form against the recurrence itself: growth or decay over 60 steps."""
    for K2, Gamma, dt in [(5e4, 2e7, 1e-3), (300.0, 2e4, 1e-3), (2500.0, 2e5, 1e-3)]:
        s, u_prev = 1.0, 0.0
        for _ in range(60):
            u = u_prev + dt * s
            s, u_prev = s - dt * K2 * s - dt * Gamma * u, u
        rho = inner_loop_spectral_radius(K2, Gamma, dt)
        if rho > 1.0:
            assert abs(s) > 1e3
        else:
            assert abs(s) < 1.0


def test_paper_sim_inner_loop_is_unstable_sampled_and_hydroarm_is_stable():
    """The evidence of docs/parameters.md: K dt > 2 for joint 3 at 1 [ms] and at 0.1 [ms]."""
    ps, hy = Gains.preset("paper-sim"), Gains.preset("hydroarm")
    for dt in (1e-3, 1e-4):
        assert inner_loop_spectral_radius(ps.K2[2], ps.Gamma[2], dt) > 4.0
    assert inner_loop_spectral_radius(ps.K2[0], ps.Gamma[0], 1e-3) == pytest.approx(1.0)  # marginal
    assert inner_loop_spectral_radius(ps.K2[0], ps.Gamma[0], 1e-4) < 1.0
    for i in range(3):
        assert inner_loop_spectral_radius(hy.K2[i], hy.Gamma[i], 1e-3, hy.eta2[i], hy.phi2[i]) < 0.97
        assert (hy.K2[i] + hy.eta2[i] / hy.phi2[i]) * 1e-3 <= 0.6
