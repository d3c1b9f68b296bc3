"""The FMI 3.0 co-simulation FMU of an adapter (pythonfmu3): the script ``pptc build --fmi 3`` ships.

The FMI 3.0 twin of :mod:`pptc.fmus.fmi2_script`: ``pptc_variant.json`` beside it names the adapter module
and the FMI 3.0 layer (:mod:`pptc.fmus.fmi3_layer`); the FMU class is the adapter, then the layer,
then pythonfmu3's ``Fmi3Slave``. The adapter's ``do_step`` returns a bool: True is fmi3OK, False
fmi3Discard with terminateSimulation true (pythonfmu3 alone would say false), as pythonfmu's
fmi2Discard with fmi2Terminated true, so the failure policy and what a host makes of it are the same.
"""

import importlib
import json
import sys
from pathlib import Path

from pythonfmu3 import Fmi3Slave

# which adapter this FMU is: read at import time, since the class below derives from it (kept when the
# host runs this file again in the same namespace: the first extraction folder may be gone by then)
_VARIANT_PATH = Path(__file__).with_name("pptc_variant.json")
if "_VARIANT" not in globals():
    if not _VARIANT_PATH.is_file():
        raise ImportError(f"{_VARIANT_PATH}: missing; this FMU's resources are incomplete")
    _VARIANT = json.loads(_VARIANT_PATH.read_text("utf-8"))
_adapter = importlib.import_module(_VARIANT["adapter"]).Adapter
_layer = importlib.import_module(_VARIANT["layer"]).Fmi3Layer

# No reference given back as in fmus/fmi2_script.py: pythonfmu3 0.3.4's binary imports this
# script with PyImport_ImportModule (a new reference, released once) instead of re-executing it in
# a borrowed namespace, so instantiating does not drain the module's references
# (tests/test_fmi3_fmus.py instantiates 300 times). It does insert the resources folder into
# sys.path at every instantiation: taken out again in __init__, as in fmi2_script.py.


class PptcFmu3(_adapter, _layer, Fmi3Slave):     # type: ignore[valid-type,misc]  # both loaded by name
    """The adapter's FMU for FMI 3.0; batched Float64 access and Int32 reads go straight to the adapter's
    compiled requests (:class:`pptc.fmus.core.Adapter`)."""

    get_float64 = _adapter.get_floats
    set_float64 = _adapter.set_floats
    get_int32 = _adapter.get_integers

    def __init__(self, **kwargs):
        # the binary put the resources folder first on sys.path to import this script (at every
        # instantiation, never taken out): out again, now that the script and what it imports are loaded
        # (only in the binary's call, the one with a logger: as in fmi2_script.py)
        if "logger" in kwargs and sys.path and sys.path[0] == kwargs.get("resources"):
            del sys.path[0]
        super().__init__(**kwargs)

    def setup_experiment(self, start_time):
        """fmi3EnterInitializationMode with its startTime: the binary ``pptc build`` ships calls this
        instead of ``enter_initialization_mode`` (pythonfmu3 0.3.4's drops the start time,
        :mod:`pptc.fmubuild.start_time`): the adapter's clock starts there, as with FMI 2.0's
        fmi2SetupExperiment, and initialization mode is entered."""
        super().setup_experiment(start_time)
        self.enter_initialization_mode()

    def do_step(self, current_time, step_size):
        """The adapter's step; a refused one is fmi3Discard with terminateSimulation true
        (:attr:`pptc.fmus.fmi3_layer.Fmi3Layer.DISCARDED`), as FMI 2.0's discard says terminated."""
        return super().do_step(current_time, step_size) or self.DISCARDED
