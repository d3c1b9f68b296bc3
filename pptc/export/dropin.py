"""Run an exported SSP archive in other FMI tools, each in its own process.

Used by ``tests/test_dropin.py`` and ``bench/tools.py``. Every runner returns a dict of numpy
arrays (``t`` and the signals it could read) plus ``wall_s``, the tool's own simulation time
(loading the archive to the end of the run, measured inside the subprocess).

- :func:`run_libcosim` - libcosimpy (Open Simulation Platform), in-process in the subprocess;
- :func:`run_ecospy` - ecospy (Ecos) in-process; ``libtbb.so.12`` (PyPI package ``tbb``) is
  preloaded with RTLD_GLOBAL, since ``libecosc.so`` needs it and the loader will not find it;
- :func:`run_ecos_cli` - the ``ecos`` program shipped in the ecospy wheel, a native host: it
  needs ``LD_PRELOAD`` of libpython (pythonfmu FMUs call into Python), tbb and its own folder on
  ``LD_LIBRARY_PATH``, and the wheel's missing executable bit restored (copied to a work folder);
- :func:`run_fmpy_ssp` - fmpy's ``simulate_ssp``;
- :func:`without_bindings` - a copy of an archive without its parameter bindings, for a host that
  applies every binding it finds (libcosim): what it then runs are the FMUs' own defaults.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import sysconfig
import tempfile
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np

__all__ = ["run_libcosim", "run_ecospy", "run_ecos_cli", "run_fmpy_ssp", "without_bindings", "libpython",
           "tbb_library"]


def libpython() -> Path:
    """The shared libpython of this interpreter (for LD_PRELOAD in native hosts)."""
    return Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")


def tbb_library() -> Path:
    """libtbb.so.12 as installed by the PyPI package ``tbb``."""
    return Path(sys.prefix) / "lib" / "libtbb.so.12"


def _python(script: str, timeout: float = 600) -> dict:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True,
                         timeout=timeout)
    if out.returncode != 0:
        raise RuntimeError(f"tool run failed ({out.returncode}): {out.stderr[-2000:]}")
    data = json.loads(out.stdout.strip().splitlines()[-1])
    return {k: (np.array(v) if isinstance(v, list) else v) for k, v in data.items()}


def run_libcosim(ssp: Path, stop: float, step: float, pass_step: bool = True) -> dict:
    """libcosim's fixed-step algorithm on the archive; e1 of the instance ``controller``.

    ``pass_step=False`` lets libcosim take the step from the archive (its OSP annotation);
    ``step`` then only sizes the observer's buffer."""
    create = (f"CosimExecution.from_ssp_file({str(ssp)!r}, step_size=int(round({step!r} * 1e9)))" if pass_step
              else f"CosimExecution.from_ssp_file({str(ssp)!r})")
    return _python(f"""
        import json, time
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        log_output_level(CosimLogLevel.ERROR)
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimObserver import CosimObserver
        t0 = time.perf_counter()
        ex = {create}   # libcosim counts time in integer ns
        ctrl = ex.slave_index_from_instance_name("controller")
        refs = {{v.name.decode(): v.reference for v in ex.slave_variables(ctrl)}}
        obs = CosimObserver.create_time_series(buffer_size=int({stop!r} / {step!r}) + 10)
        ex.add_observer(obs)
        obs.start_time_series(ctrl, refs["e1"], CosimVariableType.REAL)
        ex.simulate_until(int(round({stop!r} * 1e9)))
        wall = time.perf_counter() - t0
        times, steps, values = obs.time_series_real_samples(ctrl, refs["e1"], from_step=0,
                                                            sample_count=int({stop!r} / {step!r}) + 10)
        print(json.dumps({{"t": [x * 1e-9 for x in times], "e1": list(values), "wall_s": wall}}))
    """)


def run_ecospy(ssp: Path, stop: float, step: float, parameter_set: str | None = "scenario") -> dict:
    """Ecos in-process: x1 and e1 read before each step; ``parameter_set=None`` applies none."""
    return _python(f"""
        import ctypes, json, time
        ctypes.CDLL({str(tbb_library())!r}, mode=ctypes.RTLD_GLOBAL)
        from ecospy import EcosLib, EcosSimulation
        EcosLib.set_log_level("warn")
        t, x1, e1 = [], [], []
        t0 = time.perf_counter()
        with EcosSimulation(step_size={step!r}, ssp_path={str(ssp)!r}) as sim:
            sim.init(parameter_set={parameter_set!r})
            for k in range(int(round({stop!r} / {step!r}))):
                t.append(sim.get_time())
                x1.append(sim.get_real("plant::x1"))
                e1.append(sim.get_real("controller::e1"))
                sim.step()
            sim.terminate()
        print(json.dumps({{"t": t, "x1": x1, "e1": e1, "wall_s": time.perf_counter() - t0}}))
    """)


def run_ecos_cli(ssp: Path, stop: float, step: float, parameter_set: str | None = "scenario") -> dict:
    """The native ``ecos simulate`` program on the archive; its CSV (6 significant digits).
    ``parameter_set=None``: no ``--parameterSet``, so no parameter set is applied."""
    src = Path(importlib.util.find_spec("ecospy").submodule_search_locations[0]) / "binaries"  # type: ignore[union-attr,index]
    work = Path(tempfile.mkdtemp(prefix="pptc_ecos_"))
    try:
        for name in ("ecos", "libecosc.so", "proxyfmu"):
            shutil.copy2(src / name, work / name)
        for name in ("ecos", "proxyfmu"):
            (work / name).chmod((work / name).stat().st_mode | stat.S_IXUSR)
        env = {**os.environ, "LD_PRELOAD": str(libpython()),
               "LD_LIBRARY_PATH": os.pathsep.join([str(tbb_library().parent), str(work)]),
               "PATH": os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])}
        t0 = time.perf_counter()
        chosen = [] if parameter_set is None else ["--parameterSet", parameter_set]
        out = subprocess.run([str(work / "ecos"), "simulate", "--path", str(ssp), "--stopTime", repr(stop),
                              "--stepSize", repr(step), *chosen, "--noParallel", "-l", "warn"], cwd=work, env=env,
                             capture_output=True, text=True, timeout=600)
        wall = time.perf_counter() - t0
        if out.returncode != 0:
            raise RuntimeError(f"ecos failed ({out.returncode}): {out.stderr[-2000:]}")
        (csv_file,) = work.glob("*.csv")
        with open(csv_file) as f:
            rows = list(csv.reader(f))
        header = [h.strip() for h in rows[0]]
        # only the columns wanted: ecos writes every variable, the String error_message outputs too
        cols = [header.index(name) for name in ("time", "plant::x1[REAL]", "controller::e1[REAL]")]
        data = np.array([[row[i] for i in cols] for row in rows[1:]], dtype=float)
        return {"t": data[:, 0], "x1": data[:, 1], "e1": data[:, 2], "wall_s": wall}
    finally:
        shutil.rmtree(work, ignore_errors=True)


def run_fmpy_ssp(ssp: Path, stop: float, step: float, parameters: dict | None = None) -> dict:
    """fmpy's simulate_ssp; it ignores the SSD's parameter bindings, so an archive of the FMUs
    as built (``--defaults generic``) needs ``parameters`` (``{"component.parameter": value}``),
    passed as its parameter_set; the default archive needs none."""
    return _python(f"""
        import json, time
        from fmpy.ssp.ssd import Parameter, ParameterSet
        from fmpy.ssp.simulation import simulate_ssp
        params = {dict(parameters or {})!r}
        pset = ParameterSet(name="scenario", parameters=[Parameter(name=k, type="Real", value=v)
                                                         for k, v in params.items()]) if params else None
        t0 = time.perf_counter()
        res = simulate_ssp({str(ssp)!r}, stop_time={stop!r}, step_size={step!r}, parameter_set=pset)
        wall = time.perf_counter() - t0
        print(json.dumps({{"t": res["time"].tolist(), "x1": res["plant.x1"].tolist(), "v": res["plant.v"].tolist(),
                          "wall_s": wall}}))
    """)


def without_bindings(ssp: Path, target: Path) -> Path:
    """Write ``target``: the archive ``ssp`` with every ``ssd:ParameterBindings`` element of its SSD
    removed (as :mod:`pptc.export.ssp` writes them), the FMUs unchanged; returns ``target``."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "SystemStructure.ssd":
                text = re.sub(r"<ssd:ParameterBindings>.*?</ssd:ParameterBindings>", "", data.decode(), flags=re.S)
                if "ParameterBinding" in text:
                    raise ValueError(f"{ssp}: parameter bindings that pptc export-ssp does not write")
                data = text.encode()
            dst.writestr(info, data)
    return Path(target)
