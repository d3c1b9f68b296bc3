"""The FMI 2.0 co-simulation FMU of an adapter (pythonfmu): the script ``pptc build`` ships.

``pptc_variant.json`` beside it names the adapter module (:mod:`fmus.plant_fmu`,
:mod:`fmus.controller_fmu` or :mod:`fmus.reference_fmu`, renamed in the FMU) and the FMI 2.0
layer (:mod:`fmus.fmi2_layer`); the FMU class is the adapter, then the layer, then pythonfmu's
``Fmi2Slave``. No mathematics and no variables here: they are the adapter's interface.
"""

import importlib
import json
from pathlib import Path

from pythonfmu import Fmi2Slave

# which adapter this FMU is: read at import time, since the class below derives from it (kept when the
# host runs this file again in the same namespace: the first extraction folder may be gone by then)
_VARIANT_PATH = Path(__file__).with_name("pptc_variant.json")
if "_VARIANT" not in globals():
    if not _VARIANT_PATH.is_file():
        raise ImportError(f"{_VARIANT_PATH}: missing; this FMU's resources are incomplete")
    _VARIANT = json.loads(_VARIANT_PATH.read_text("utf-8"))
_adapter = importlib.import_module(_VARIANT["adapter"]).Adapter
_layer = importlib.import_module(_VARIANT["layer"]).Fmi2Layer


# pythonfmu 0.7.0's binary re-executes this file in this module's namespace at every instantiation
# and then releases a reference to that namespace it never took (Py_DECREF of PyModule_GetDict's
# borrowed dict in its findClass): every instantiation costs the dict one reference, and once they
# are used up the interpreter crashes at the next instantiation. Functions defined in a module hold
# such references; this script defines almost none, so it holds them here (enough for 65,536
# instantiations of this FMU in one process).
_REFERENCES_FOR_PYTHONFMU = [globals()] * 65536


class PptcFmu2(_adapter, _layer, Fmi2Slave):
    """The adapter's FMU for FMI 2.0; batched Real access and Integer reads go straight to the adapter's
    compiled requests (:class:`fmus.core.Adapter`)."""

    get_real = _adapter.get_floats
    set_real = _adapter.set_floats
    get_integer = _adapter.get_integers
