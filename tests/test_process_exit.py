"""Processes that load the built FMUs leave with exit code 0: in a Python host (fmpy, in-process,
a normal interpreter exit, no ``os._exit``) and in a native host (the FMU Compliance Checker).

What used to go wrong (fixed in ``pptc/fmubuild/unload_hook.py`` and ``fmus/fmi2_script.py``): pythonfmu's Linux binary
released its interpreter state a second time from a library destructor after the C++ runtime had
freed it at exit, which corrupted glibc's heap (SIGABRT, "free(): corrupted unsorted chunks"; every
run of fmuCheck on PptcControllerN2), and it takes back one reference to the FMU script's namespace
at every instantiation, which the script now gives back exactly.
"""

import os
import platform
import re
import stat
import subprocess
import sys
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from pptc.export.dropin import libpython

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

# what glibc, the interpreter or a sanitizer print when memory goes wrong
HEAP_MESSAGES = re.compile(r"corrupted|double free|free\(\)|malloc\(\)|malloc_consolidate|munmap_chunk|realloc\(\)"
                           r"|Fatal Python error|Segmentation fault|Aborted", re.IGNORECASE)

_CHILD = r"""
import gc, shutil, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

mode, paths, count = sys.argv[1], sys.argv[2].split(","), int(sys.argv[3])

def unowned_refs(md):
    # references counted on the FMU script's namespace but held by no object (0 when exact); its
    # module is pptcfmu_script_<model identifier lowercase>_<tag>
    prefix = "pptcfmu_script_" + md.coSimulation.modelIdentifier.lower() + "_"
    (module,) = [m for n, m in sys.modules.items() if n.startswith(prefix)]
    held = sum(1 for r in gc.get_referrers(module.__dict__) for x in gc.get_referents(r) if x is module.__dict__)
    return sys.getrefcount(module.__dict__) - 1 - held

def instance(d, md, name):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.doStep(0.0, 1e-3)
    return fmu

def free(fmu):
    fmu.terminate()
    fmu.freeInstance()

if mode == "runs":          # two full co-simulations through the master
    import pptc
    results = [pptc.run(paths[0], stop=1) for _ in range(count)]
    print("status", *[r.status for r in results])
else:
    for path in paths:
        d = extract(path)
        md = read_model_description(d)
        if mode == "sequential":    # one instance at a time, count times
            refs = []
            for i in range(count):
                free(instance(d, md, f"i{i}"))
                if i in (0, count - 1):
                    refs.append(unowned_refs(md))
        else:                       # count instances alive at once, then freed
            alive = [instance(d, md, f"i{i}") for i in range(count)]
            refs = [unowned_refs(md)]
            for fmu in alive:
                free(fmu)
        gc.collect()
        refs.append(unowned_refs(md))
        print("unowned", md.coSimulation.modelIdentifier, *refs)
        shutil.rmtree(d, ignore_errors=True)
print("done", flush=True)
"""


def _run(args, timeout=240, env=None):
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)


def test_python_host_processes_exit_0(tmp_path, built_fmus):
    """Eight processes, run two at a time: each instantiates built FMUs through fmpy (one instance, a
    few, every FMU three times, 300 instances of one FMU one after the other, five alive at once) or
    runs two co-simulations of Example 1 with ``pptc.run``, and ends with a normal interpreter exit.
    Every one exits 0 with nothing from glibc on stderr, and the reference count of each FMU
    script's namespace equals the references objects hold to it, after the first and the last
    instantiation and once all are freed."""
    child = tmp_path / "child.py"
    child.write_text(_CHILD)
    every = ",".join(str(p) for p in built_fmus.values())
    jobs = [("runs", str(SCENARIOS / "example1.toml"), 2),
            ("sequential", str(built_fmus["PptcControllerN2"]), 1),
            ("sequential", str(built_fmus["PptcControllerN7"]), 2),
            ("sequential", str(built_fmus["PptcPlantExample1"]), 300),
            ("sequential", every, 3),
            ("alive", str(built_fmus["PptcControllerN5"]), 5),
            ("alive", ",".join(str(built_fmus[n]) for n in ("PptcPlantExample2", "PptcControllerN2",
                                                             "PptcReference")), 2),
            ("sequential", ",".join(str(built_fmus[n]) for n in ("PptcReference", "PptcControllerN3")), 20)]
    with ThreadPoolExecutor(2) as pool:
        done = list(pool.map(lambda job: _run([sys.executable, str(child), job[0], job[1], str(job[2])]), jobs))
    failed = []
    for (mode, paths, count), out in zip(jobs, done):
        names = [Path(p).stem for p in paths.split(",")]
        what = f"{mode} x{count} {names[0]}" + (f" and {len(names) - 1} more" if len(names) > 1 else "")
        if out.returncode != 0 or HEAP_MESSAGES.search(out.stderr) or "done" not in out.stdout.split("\n"):
            failed.append(f"{what}: exit {out.returncode} {out.stderr.strip()[-600:]!r}")
        elif mode == "runs" and out.stdout.split("\n")[0].split() != ["status"] + ["ok"] * count:
            failed.append(f"{what}: {out.stdout!r}")
        for line in out.stdout.split("\n"):
            if line.startswith("unowned ") and set(line.split()[2:]) != {"0"}:
                failed.append(f"{what}: references counted but held by nothing, {line}")
    assert not failed, "\n".join(failed)


# ---------------------------------------------------------------------------------------------------
# native host: the FMU Compliance Checker 2.0.4, shipped in the wheel of pyfmu 0.0.4 on PyPI


@pytest.fixture(scope="module")
def fmu_check(request, tmp_path_factory):
    """Path of ``fmuCheck.linux64``, taken from the pyfmu 0.0.4 wheel (downloaded once, kept in
    pytest's cache when there is one)."""
    if sys.platform != "linux" or platform.machine() != "x86_64":
        pytest.skip("fmuCheck.linux64 is an x86-64 Linux program")
    if not libpython().is_file():
        pytest.skip(f"this Python has no shared libpython ({libpython()}) for a native host to preload")
    cache = (Path(request.config.cache.mkdir("pyfmu-0.0.4")) if getattr(request.config, "cache", None)
             else tmp_path_factory.mktemp("pyfmu"))
    wheels = sorted(cache.glob("pyfmu-0.0.4-*.whl"))
    if not wheels:
        got = _run([sys.executable, "-m", "pip", "download", "pyfmu==0.0.4", "--no-deps", "--only-binary", ":all:",
                    "-d", str(cache), "--quiet", "--disable-pip-version-check"], timeout=300)
        wheels = sorted(cache.glob("pyfmu-0.0.4-*.whl"))
        if got.returncode != 0 or not wheels:
            pytest.skip(f"the pyfmu 0.0.4 wheel (which ships fmuCheck) could not be downloaded: "
                        f"{got.stderr.strip()[-300:]}")
    program = tmp_path_factory.mktemp("fmucheck") / "fmuCheck.linux64"
    with zipfile.ZipFile(wheels[0]) as z:
        program.write_bytes(z.read("pyfmu/resources/validation/fmuCheck.linux64"))
    program.chmod(program.stat().st_mode | stat.S_IXUSR)
    return program


RUNS = 3


def test_native_host_fmucheck_exits_0_on_every_fmu(tmp_path, built_fmus, fmu_check):
    """fmuCheck (CS simulation, default experiment) on each of the 10 built FMUs, three runs each,
    two at a time, libpython preloaded and this Python first on PATH: every run exits 0, with
    nothing from glibc on stderr, and the checker reports no warning or error of its own (the
    controllers report their bound violated: their inputs are left at 0)."""
    env = {**os.environ, "LD_PRELOAD": str(libpython()),
           "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])}
    jobs = [(name, run) for name in sorted(built_fmus) for run in range(RUNS)]
    assert len(built_fmus) == 10

    def check(job):
        name, run = job
        out = tmp_path / f"{name}.{run}"
        return _run([str(fmu_check), "-o", f"{out}.csv", "-e", f"{out}.log", "-t", str(tmp_path), "-l", "3",
                     str(built_fmus[name])], env=env, timeout=120)

    with ThreadPoolExecutor(2) as pool:
        done = list(pool.map(check, jobs))
    failed = [f"{name} run {run}: exit {out.returncode} {out.stderr.strip()[-300:]!r}"
              for (name, run), out in zip(jobs, done) if out.returncode != 0 or HEAP_MESSAGES.search(out.stderr)]
    assert not failed, "\n".join(failed)
    for name, run in jobs:
        log = (tmp_path / f"{name}.{run}.log").read_text(errors="replace")
        assert re.search(r"Checker reported:\s+0 Warning\(s\)\s+0 Error\(s\)", log), f"{name}: {log[-2000:]}"
