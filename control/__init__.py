"""hydroarm.control: the controller interface, the fuzzy engine and the disturbance observer.

- :mod:`~hydroarm.control.interface`: :class:`Measurement`, :class:`Reference`,
  :class:`Command`, :class:`Diagnostics` and the abstract :class:`Controller`.
- :mod:`~hydroarm.control.fuzzy`: Mamdani two-input systems loaded from TOML (paper Sec. 3.2,
  Tables 1 and 2), :func:`load_fls1`, :func:`load_fls2`.
- :mod:`~hydroarm.control.observer`: the nonlinear disturbance observer (Sec. 3.3).
"""

from hydroarm.control.fuzzy import (
    FuzzySet,
    FuzzySystem,
    FuzzyVariable,
    JointFuzzySystems,
    load_fls1,
    load_fls2,
)
from hydroarm.control.interface import (
    DIAGNOSTIC_FIELDS,
    Command,
    Controller,
    Diagnostics,
    Measurement,
    Reference,
)
from hydroarm.control.observer import DisturbanceObserver

__all__ = [
    "DIAGNOSTIC_FIELDS",
    "Command",
    "Controller",
    "Diagnostics",
    "DisturbanceObserver",
    "FuzzySet",
    "FuzzySystem",
    "FuzzyVariable",
    "JointFuzzySystems",
    "Measurement",
    "Reference",
    "load_fls1",
    "load_fls2",
]
