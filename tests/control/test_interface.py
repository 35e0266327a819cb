"""The controller interface: validated records and the abstract Controller."""

from __future__ import annotations

import numpy as np
import pytest
from hydroarm.control import (
    DIAGNOSTIC_FIELDS,
    Command,
    Controller,
    Diagnostics,
    Measurement,
    Reference,
)

from hydroarm.errors import HydroarmError, MeasurementError, ParameterError, SimulationDiverged

Q = np.array([0.1, 0.6, 0.8])
P = np.array([5e6, 3e6, 4e6, 4e6, 6e6, 2e6])


def good_measurement(**kw) -> dict:
    base = dict(t=0.25, q=Q, qd=np.zeros(3), p=P)
    base.update(kw)
    return base


def test_measurement_stores_read_only_copies():
    q = Q.copy()
    m = Measurement(**good_measurement(q=q, qd_measured=0))
    q[0] = 99.0
    assert m.q[0] == 0.1 and m.q.dtype == np.float64
    assert m.qd_measured is False
    with pytest.raises(ValueError):
        m.q[0] = 1.0
    with pytest.raises(AttributeError):
        m.q = np.zeros(3)
    assert np.array_equal(m.pressures, P.reshape(3, 2)) and m.pressures[1, 0] == P[2]


@pytest.mark.parametrize("field", ["q", "qd", "p"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_measurement_non_finite_names_the_field(field, bad):
    value = (P if field == "p" else Q).copy()
    value[1] = bad
    with pytest.raises(MeasurementError, match=rf"^Measurement\.{field} is not finite") as info:
        Measurement(**good_measurement(**{field: value}))
    assert "\n" not in str(info.value)


def test_measurement_bad_time_and_shapes():
    with pytest.raises(MeasurementError, match=r"^Measurement\.t is not finite"):
        Measurement(**good_measurement(t=np.nan))
    with pytest.raises(MeasurementError, match=r"^Measurement\.t must be a number"):
        Measurement(**good_measurement(t="now"))
    with pytest.raises(MeasurementError, match=r"^Measurement\.q must have shape \(3,\), got shape \(2,\)"):
        Measurement(**good_measurement(q=[0.0, 1.0]))
    with pytest.raises(MeasurementError, match=r"^Measurement\.p must have shape \(6,\), got shape \(3, 2\)"):
        Measurement(**good_measurement(p=P.reshape(3, 2)))
    with pytest.raises(MeasurementError, match=r"^Measurement\.qd must be 3 numbers"):
        Measurement(**good_measurement(qd="fast"))
    assert issubclass(MeasurementError, HydroarmError) and issubclass(MeasurementError, ValueError)


@pytest.mark.parametrize("field", ["q_d", "qd_d", "qdd_d"])
def test_reference_validation_names_the_field(field):
    kw = dict(q_d=Q, qd_d=np.zeros(3), qdd_d=np.zeros(3))
    bad = Q.copy()
    bad[2] = np.nan
    with pytest.raises(MeasurementError, match=rf"^Reference\.{field} is not finite"):
        Reference(**{**kw, field: bad})
    with pytest.raises(MeasurementError, match=rf"^Reference\.{field} must have shape \(3,\)"):
        Reference(**{**kw, field: np.zeros(4)})
    r = Reference.hold(Q)
    assert np.array_equal(r.q_d, Q) and not r.qd_d.any() and not r.qdd_d.any()


def test_diagnostics_defaults_are_nan_free_and_fields_are_checked():
    d = Diagnostics()
    assert DIAGNOSTIC_FIELDS == ("s1", "s2", "x3d", "K1", "Km", "d_hat", "saturated")
    for name, v in d.to_dict().items():
        assert v.shape == (3,) and np.isfinite(v.astype(float)).all(), name
    assert d.saturated.dtype == np.bool_ and not d.saturated.any()
    s1 = np.array([1.0, 2.0, 3.0])
    d = Diagnostics(s1=s1, saturated=[True, False, True])
    s1[0] = -5.0
    assert d.s1[0] == 1.0 and d.saturated.tolist() == [True, False, True]
    with pytest.raises(ParameterError, match=r"Diagnostics\.K1 must have shape \(3,\)"):
        Diagnostics(K1=np.zeros(2))


def test_command_rejects_non_finite_voltage():
    c = Command([1.0, -2.0, 15.0])
    assert c.u.tolist() == [1.0, -2.0, 15.0] and isinstance(c.diagnostics, Diagnostics)
    with pytest.raises(SimulationDiverged, match="non-finite command"):
        Command([0.0, np.nan, 0.0])
    with pytest.raises(ParameterError, match=r"Command\.u must have shape \(3,\)"):
        Command(np.zeros(4))
    with pytest.raises(ParameterError, match="Diagnostics"):
        Command(np.zeros(3), diagnostics={"s1": 0})


class Hold(Controller):
    """A minimal concrete controller: PD on valve voltage."""

    name = "hold"

    def reset(self) -> None:
        self.calls = 0

    def update(self, t, measurement, reference):
        self.calls += 1
        e = measurement.q - reference.q_d
        return Command(-10.0 * e, Diagnostics(s1=e))


def test_controller_base():
    with pytest.raises(TypeError):
        Controller(1e-3)  # abstract
    c = Hold(1e-3)
    c.reset()
    m = Measurement(**good_measurement(q=Q + 0.01))
    cmd = c.update(m.t, m, Reference.hold(Q))
    assert c.dt == 1e-3 and c.name == "hold" and c.calls == 1
    assert np.allclose(cmd.u, -0.1) and "hold" in repr(c)
    for bad in (0.0, -1e-3, np.nan, np.inf):
        with pytest.raises(ParameterError, match="dt"):
            Hold(bad)

    class Nameless(Hold):
        name = ""

    with pytest.raises(ParameterError, match="name"):
        Nameless(1e-3)
