"""The instance class for a model description: FMI 2.0 or 3.0."""

from __future__ import annotations

from .instance import FmuInstance
from .instance2 import Fmi2Instance
from .instance3 import Fmi3Instance
from .modeldesc import is_fmi3

__all__ = ["instance_class", "FmuInstance", "Fmi2Instance", "Fmi3Instance"]


def instance_class(md) -> type:
    """:class:`Fmi3Instance` for an FMI 3.0 model description, else :class:`Fmi2Instance`."""
    return Fmi3Instance if is_fmi3(md) else Fmi2Instance
