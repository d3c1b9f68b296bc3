"""The MTN-PPTC controller: prescribed performance, MTN/RBF bases, backstepping law.

Pure Python and numpy; never imports any FMI code. Imports inside this package
are relative so that the controller FMU can ship it under a unique name.
"""

from .basis import MTNBasis, RBFBasis, mtn_size
from .controller import SampledController, resolve_band
from .errors import BoundViolation, InitialErrorOutsideBand
from .law import LawOutput, PPTCLaw, make_bases
from .parameters import APPROXIMATORS, BANDS, PRESETS, ControllerParameters, generic_parameters, preset
from .performance import Band, PerformanceFunction
from .settings import SCALAR_SETTINGS, controller_settings, parameters_from_settings
from .trajectory import SineTrajectory

__all__ = [
    "MTNBasis", "RBFBasis", "mtn_size",
    "SampledController", "resolve_band",
    "BoundViolation", "InitialErrorOutsideBand",
    "LawOutput", "PPTCLaw", "make_bases",
    "APPROXIMATORS", "BANDS", "PRESETS", "ControllerParameters", "generic_parameters", "preset",
    "Band", "PerformanceFunction", "SineTrajectory",
    "SCALAR_SETTINGS", "controller_settings", "parameters_from_settings",
]
