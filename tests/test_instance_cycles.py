"""Instantiate/free cycles leave the host as they found it, as far as the FMUs' own code goes:
``sys.path`` does not grow, and memory grows no more than with a bare pythonfmu FMU (figures and causes:
docs/interop.md, "Instances and memory"; ``python bench/instance_cycles.py`` prints them).

Both binaries insert the FMU's resources folder into ``sys.path`` at every instantiation and never take
it out; the FMU scripts take it out again (fmus/fmi2_script.py, fmi3_script.py). pythonfmu 0.7.0's
findClass keeps, never released, a list of the MRO of every class in the namespace of its second run
of the script, with the repr of each class: a bare FMU's own class anew at every instantiation; the
FMI 2.0 script leaves it only its module's class. What is left (the repr strings, the path string the
binaries never release, fmpy's own share) is the library's.
"""

from __future__ import annotations

import gc
import shutil
import sys
import tracemalloc
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

pytestmark = pytest.mark.xdist_group("fmi3")

BARE = {2: '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class PptcBareFmi2(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
''', 3: '''
from pythonfmu3 import Fmi3Causality, Fmi3Slave, Float64


class PptcBareFmi3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent))
        self.register_variable(Float64("y", causality=Fmi3Causality.output))

    def do_step(self, current_time, step_size):
        return True
'''}


@pytest.fixture(scope="module")
def fmus(built_fmus, tmp_path_factory):
    """``{(kind, fmi): path}``: the reference FMU ("pptc") and a bare pythonfmu FMU ("bare"), FMI 2.0 and 3.0."""
    from pythonfmu import FmuBuilder
    from pythonfmu3 import FmuBuilder as Fmu3Builder

    from pptc.fmubuild import build_all
    from pptc.fmubuild.unload_hook import disable_unload_hook

    out = tmp_path_factory.mktemp("bare")
    paths = {("pptc", 2): built_fmus["PptcReference"]}
    (paths[("pptc", 3)],) = build_all(built_fmus["PptcReference"].parent / "fmi3", names=["PptcReference"],
                                      log=lambda *_: None, fmi=3)
    for fmi, builder in ((2, FmuBuilder), (3, Fmu3Builder)):
        script = out / f"pptc_bare_fmi{fmi}.py"
        script.write_text(BARE[fmi], encoding="utf-8")
        saved = list(sys.path)
        try:
            paths[("bare", fmi)] = Path(builder.build_FMU(script, dest=out, needsExecutionTool=False))
        finally:
            sys.path[:] = saved
        disable_unload_hook(paths[("bare", fmi)])     # as pptc build does: no double release at exit
    return paths


def _cycle(fmu, fmi3: bool, free) -> None:
    """One instantiate/initialize/step/terminate/free cycle of ``fmu`` (``free``: how it is freed)."""
    fmu.instantiate()
    if fmi3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 1e-3)
    fmu.terminate()
    free(fmu)


def _cycles(path: Path, n: int, new_host_object: bool = True) -> None:
    """``n`` cycles through fmpy: a new fmpy object each time (as fmpy's simulate_fmu makes, the library
    loaded and freed each time), or one object whose library stays loaded (fmi2FreeInstance /
    fmi3FreeInstance only: what is left is the FMU's, not fmpy's)."""
    md = read_model_description(str(path))
    folder = extract(str(path))
    fmi3 = md.fmiVersion.startswith("3")
    cls = FMU3Slave if fmi3 else FMU2Slave

    def host(i):
        return cls(guid=md.guid, unzipDirectory=folder, instanceName=f"c{i}",
                   modelIdentifier=md.coSimulation.modelIdentifier)
    try:
        if new_host_object:
            for i in range(n):
                _cycle(host(i), fmi3, lambda fmu: fmu.freeInstance())
            return
        fmu = host(0)
        free = fmu.fmi3FreeInstance if fmi3 else fmu.fmi2FreeInstance
        for _ in range(n):
            _cycle(fmu, fmi3, lambda fmu: free(fmu.component))
        fmu.freeLibrary()
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _heap_per_cycle(path: Path, n: int) -> float:
    """Bytes per cycle that tracemalloc still sees allocated after ``n`` cycles of one fmpy object
    (after a warm-up), the FMU's share."""
    _cycles(path, 20, new_host_object=False)
    tracemalloc.start()
    try:
        gc.collect()
        before = tracemalloc.get_traced_memory()[0]
        _cycles(path, n, new_host_object=False)
        gc.collect()
        return (tracemalloc.get_traced_memory()[0] - before) / n
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("fmi", [2, 3])
def test_400_cycles_leave_sys_path_as_it_was(fmus, fmi):
    _cycles(fmus[("pptc", fmi)], 1)                      # the first instantiation imports the FMU's code
    before = list(sys.path)
    _cycles(fmus[("pptc", fmi)], 400)
    assert sys.path == before
    grown = len(sys.path)
    _cycles(fmus[("bare", fmi)], 5)                      # what the binaries do to it without the scripts' repair
    assert len(sys.path) == grown + 5
    sys.path[:] = before


@pytest.mark.parametrize("fmi", [2, 3])
def test_memory_per_cycle_is_no_more_than_a_bare_pythonfmu_fmus(fmus, fmi):
    """Python heap per cycle, the FMU's share (one fmpy object, its library kept loaded): the project's FMU
    at most a bare pythonfmu FMU's. FMI 3.0: about equal, both the library's (measured 240-370 B against
    270-340 B: a few hundred bytes of dicts and lists that grow now and then, so within 128 B); FMI 2.0:
    measured 1.6-1.8 kB against 7.0 kB, the bare FMU's own class kept anew at every instantiation by
    pythonfmu 0.7.0's findClass."""
    saved = list(sys.path)
    try:
        ours, bare = _heap_per_cycle(fmus[("pptc", fmi)], 150), _heap_per_cycle(fmus[("bare", fmi)], 150)
    finally:
        sys.path[:] = saved
    print(f"FMI {fmi}.0: {ours:.0f} B/cycle (a bare pythonfmu FMU: {bare:.0f})")
    assert ours <= bare + 128
    if fmi == 2:
        assert ours < bare / 2
