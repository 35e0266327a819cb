"""The closed-loop simulator: plant (Pinocchio + hydraulics, RK4), sensors, scenarios, results.

:func:`load_scenario` reads a validated scenario (built-in name or TOML path), :func:`simulate`
runs it and returns a :class:`Result`; :func:`load_result` reads a saved result folder.
"""

from hydroarm.sim.plant import Plant, integrate_reference, rk4_rigid
from hydroarm.sim.result import SERIES, Result, load_result
from hydroarm.sim.scenario import Scenario, builtin_scenarios, load_scenario
from hydroarm.sim.simulate import build_controller, build_plant, simulate

__all__ = ["Plant", "Result", "SERIES", "Scenario", "build_controller", "build_plant", "builtin_scenarios",
           "integrate_reference", "load_result", "load_scenario", "rk4_rigid", "simulate"]
