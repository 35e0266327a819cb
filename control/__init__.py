"""hydroarm.control: the controller interface, the fuzzy engine, the disturbance observer and the
controllers (paper Sec. 3).

- :mod:`~hydroarm.control.interface`: :class:`Measurement`, :class:`Reference`,
  :class:`Command`, :class:`Diagnostics` and the abstract :class:`Controller`.
- :mod:`~hydroarm.control.fuzzy`: Mamdani two-input systems loaded from TOML (paper Sec. 3.2,
  Tables 1 and 2), :func:`load_fls1`, :func:`load_fls2`.
- :mod:`~hydroarm.control.observer`: the nonlinear disturbance observer (Sec. 3.3).
- :mod:`~hydroarm.control.bsmc`, :mod:`~hydroarm.control.fbsmc`, :mod:`~hydroarm.control.afbsmc`,
  :mod:`~hydroarm.control.pid`: the controllers; :mod:`~hydroarm.control.gains`: gains and presets;
  :mod:`~hydroarm.control.registry`: :data:`CONTROLLERS`, :data:`PRESETS`, :func:`make_controller`,
  :func:`register` (a user's controller by name; ``module:Class`` names work too, docs/controllers.md).
"""

from hydroarm.control.afbsmc import AFBSMC
from hydroarm.control.bsmc import BSMC
from hydroarm.control.fbsmc import FBSMC
from hydroarm.control.fuzzy import (
    FuzzySet,
    FuzzySystem,
    FuzzyVariable,
    JointFuzzySystems,
    load_fls1,
    load_fls2,
)
from hydroarm.control.gains import GAIN_KEYS, GAIN_PRESETS, Gains, inner_loop_spectral_radius
from hydroarm.control.interface import (
    DIAGNOSTIC_FIELDS,
    Command,
    Controller,
    Diagnostics,
    Measurement,
    Reference,
)
from hydroarm.control.observer import DisturbanceObserver
from hydroarm.control.pid import JointPID
from hydroarm.control.registry import (
    CONTROLLERS,
    PRESETS,
    controller_names,
    make_controller,
    register,
    resolve_controller,
)

__all__ = [
    "AFBSMC",
    "BSMC",
    "CONTROLLERS",
    "Command",
    "Controller",
    "DIAGNOSTIC_FIELDS",
    "Diagnostics",
    "DisturbanceObserver",
    "FBSMC",
    "FuzzySet",
    "FuzzySystem",
    "FuzzyVariable",
    "GAIN_KEYS",
    "GAIN_PRESETS",
    "Gains",
    "JointFuzzySystems",
    "JointPID",
    "Measurement",
    "PRESETS",
    "Reference",
    "controller_names",
    "inner_loop_spectral_radius",
    "load_fls1",
    "load_fls2",
    "make_controller",
    "register",
    "resolve_controller",
]
