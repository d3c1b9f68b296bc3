"""Plant models: strict-feedback dynamics (eq. 1) with backlash-like hysteresis (eq. 2).

Pure Python (numpy-free on the hot path); never imports any FMI code. Imports
inside this package are relative so that the plant FMU can ship it under a
unique package name.
"""

from .hysteresis import BacklashHysteresis, HysteresisParameters, backlash_move, backlash_rate
from .integrate import rk4_advance, substeps_for
from .description import DescriptionError, PlantDescription, load_description, parse_description
from .expressions import ExpressionError
from .gains import ControllabilityLoss
from .limits import LIMIT_KEYS, ActuatorLimiter
from .models import EXAMPLES, StrictFeedbackModel, example_description, make_model
from .plant import HystereticPlant
from .settings import check_settings, make_plant, plant_settings

__all__ = [
    "BacklashHysteresis",
    "HysteresisParameters",
    "backlash_move",
    "backlash_rate",
    "rk4_advance",
    "substeps_for",
    "DescriptionError",
    "PlantDescription",
    "load_description",
    "parse_description",
    "ExpressionError",
    "ControllabilityLoss",
    "LIMIT_KEYS",
    "ActuatorLimiter",
    "EXAMPLES",
    "StrictFeedbackModel",
    "example_description",
    "make_model",
    "HystereticPlant",
    "check_settings",
    "make_plant",
    "plant_settings",
]
