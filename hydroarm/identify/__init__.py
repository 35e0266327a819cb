"""hydroarm.identify: fit a machine's hydraulic parameters and payload to logged runs (docs/identification.md)."""

from hydroarm.identify.fit import DEFAULT_SCALES, FitResult, Replay, identify, prediction_errors, validate
from hydroarm.identify.logs import MeasuredLog, read_log
from hydroarm.identify.params import FITTABLE, ParamSpec, apply_params, parse_params

__all__ = ["DEFAULT_SCALES", "FITTABLE", "FitResult", "MeasuredLog", "ParamSpec", "Replay", "apply_params",
           "identify", "parse_params", "prediction_errors", "read_log", "validate"]
