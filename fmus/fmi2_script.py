"""The FMI 2.0 co-simulation FMU of an adapter (pythonfmu): the script ``pptc build`` ships.

``pptc_variant.json`` beside it names the adapter module (:mod:`pptc.fmus.plant_fmu`,
:mod:`pptc.fmus.controller_fmu` or :mod:`pptc.fmus.reference_fmu`, renamed in the FMU) and the FMI 2.0
layer (:mod:`pptc.fmus.fmi2_layer`); the FMU class is the adapter, then the layer, then pythonfmu's
``Fmi2Slave``. No mathematics and no variables here: they are the adapter's interface.
"""

import ctypes
import importlib
import json
import sys
from pathlib import Path

from pythonfmu import Fmi2Slave

# which adapter this FMU is: read at import time, since the class below derives from it (kept when the
# host runs this file again with this namespace as its globals: the first extraction folder may be gone)
_VARIANT_PATH = Path(__file__).with_name("pptc_variant.json")
if "_VARIANT" not in globals():
    if not _VARIANT_PATH.is_file():
        raise ImportError(f"{_VARIANT_PATH}: missing; this FMU's resources are incomplete")
    _VARIANT = json.loads(_VARIANT_PATH.read_text("utf-8"))
_adapter = importlib.import_module(_VARIANT["adapter"]).Adapter
_layer = importlib.import_module(_VARIANT["layer"]).Fmi2Layer


# pythonfmu 0.7.0's binary, at every instantiation (its findClass), imports this module, runs this
# file once more with the module's namespace as globals and a new dict as locals, and then
# Py_DECREFs that namespace, which it got from PyModule_GetDict as a borrowed reference. That run is
# the only one whose locals are not its globals (an import runs a module with locals() is globals()),
# so it gives the namespace the one reference the binary takes back: the count stays exact, for any
# number of instances.
if locals() is not globals():
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(globals()))


class PptcFmu2(_adapter, _layer, Fmi2Slave):     # type: ignore[valid-type,misc]  # both loaded by name
    """The adapter's FMU for FMI 2.0; batched Real access and Integer reads go straight to the adapter's
    compiled requests (:class:`pptc.fmus.core.Adapter`)."""

    get_real = _adapter.get_floats
    set_real = _adapter.set_floats
    get_integer = _adapter.get_integers

    def __init__(self, **kwargs):
        # pythonfmu's binary puts the resources folder first on sys.path at every instantiation, to
        # import this script, and never takes it out: out again, now that the script and what it
        # imports are loaded (a model package imports itself through its own __path__). The binary's
        # call is the one with a logger (pythonfmu's builder instantiates without one, and takes
        # out the folder it put there itself)
        if "logger" in kwargs and sys.path and sys.path[0] == kwargs.get("resources"):
            del sys.path[0]
        super().__init__(**kwargs)


# findClass then walks this run's locals and, for every class among them, keeps a list of its MRO
# and the repr of each class in it, never released: this run's own new classes with them (~5 kB an
# instantiation). Left one name, the module's class (the one findClass takes, by that name, from the
# module), it keeps only that class's lists (docs/interop.md, "Instances and memory").
if locals() is not globals():
    locals().clear()
    locals()["PptcFmu2"] = globals()["PptcFmu2"]
