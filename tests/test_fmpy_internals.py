"""The master's use of fmpy internals (pptc/master/fmpy_internals.py) still holds for the installed fmpy."""

import ctypes
import shutil

import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from pptc.master import fmpy_internals


def _version(text):
    return tuple(int(part) for part in text.split(".")[:3] if part.isdigit())


def test_installed_fmpy_is_in_the_tested_range():
    low, high = fmpy_internals.TESTED
    assert _version(low) <= _version(fmpy.__version__) < _version(high), (
        f"fmpy {fmpy.__version__} is outside the range pptc is tested with ({low} <= version < {high}); "
        f"check pptc/master/fmpy_internals.py against it and widen TESTED and pyproject.toml")


def test_fmpy_still_has_what_the_master_uses(built_fmus):
    path = built_fmus["PptcPlantExample2"]
    md = read_model_description(str(path))
    folder = extract(str(path))
    try:
        slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName="probe")
        names = ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2GetBooleanStatus",
                 "fmi2GetRealStatus")
        # also: each raw function is called releasing the GIL (a CDLL function, not a PyDLL one), as an FMU's
        # own threads may call into Python
        problems = fmpy_internals.check(slave, names)
        assert not problems, "fmpy changed what pptc's master relies on: " + "; ".join(problems)
        assert callable(fmpy_internals.prepared(slave, "fmi2DoStep"))
        assert fmpy_internals.raw(slave, "fmi2DoStep") is not fmpy_internals.prepared(slave, "fmi2DoStep")
        slave.freeLibrary()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def test_the_check_names_a_function_that_would_hold_the_gil():
    """A PyDLL's functions keep the GIL while they run (ctypes.pythonapi is one); a CDLL's release it (the same
    library, here the interpreter's own symbols)."""
    from types import SimpleNamespace

    name = "Py_IsInitialized"
    held = SimpleNamespace(_functions={name: None}, dll=ctypes.pythonapi)
    released = SimpleNamespace(_functions={name: None}, dll=ctypes.CDLL(None))
    assert fmpy_internals.check(held, (name,)) == [f"SimpleNamespace.dll['{name}'] would hold the GIL while it runs"]
    assert fmpy_internals.check(released, (name,)) == []
