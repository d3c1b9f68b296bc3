"""The FMUs in a host that has only Python, numpy, fmpy and pythonfmu.

A fresh venv whose only packages are links to fmpy (with lxml and attrs), numpy, pythonfmu and
pythonfmu3 runs every FMU kind - the paper's plant, a controller, the reference, a plant
description - in FMI 2.0 and 3.0, three ``simulate_fmu`` calls each in one process (pythonfmu runs
the FMU's script again at every instantiation). Then an import audit: no module of this project is
loaded, and every module loaded comes from the standard library, those packages or an FMU's own
extracted files.
"""

from __future__ import annotations

import json
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HOST_PACKAGES = ("numpy", "numpy.libs", "fmpy", "lxml", "attr", "attrs", "pythonfmu", "pythonfmu3")

SCRIPT = r"""
import json, os, sys, tempfile
from fmpy import simulate_fmu
paths, deps = json.loads(sys.argv[1]), sys.argv[2]
finals = {}
for path in paths:
    for _ in range(3):
        result = simulate_fmu(path, stop_time=0.01, step_size=1e-3)
    finals[os.path.basename(os.path.dirname(path)) + "/" + os.path.basename(path)] = len(result)
allowed = (sys.base_prefix, deps, tempfile.gettempdir())
outside = sorted({m.__file__ for m in list(sys.modules.values())
                  if getattr(m, "__file__", None) and not m.__file__.startswith(allowed)})
project = sorted(m for m in sys.modules if m.split(".")[0] in ("pptc", "plant", "controller", "reference", "fmus"))
print(json.dumps({"finals": finals, "outside": outside, "project": project}))
"""


def _host_venv(tmp_path: Path) -> tuple[Path, Path]:
    site = Path(sysconfig.get_paths()["purelib"])
    deps = tmp_path / "host-packages"
    deps.mkdir()
    for name in HOST_PACKAGES:
        if (site / name).exists():
            (deps / name).symlink_to(site / name)
    venv = tmp_path / "host-venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    (next((venv / "lib").glob("python3*")) / "site-packages" / "host.pth").write_text(str(deps) + "\n")
    return venv / "bin" / "python", deps


@pytest.mark.xdist_group("fmi3")
def test_every_fmu_kind_runs_three_times_in_a_host_without_the_project(tmp_path, built_fmus):
    from pptc.fmubuild import build_all, build_description

    description = ROOT / "scenarios" / "plants" / "example4.toml"
    names = ["PptcPlantExample2", "PptcControllerN2", "PptcReference"]
    fmus = [built_fmus[n] for n in names] + [build_description(description, tmp_path / "two", log=lambda *_: None)]
    fmus += build_all(tmp_path / "three", names=names, log=lambda *_: None, fmi=3)
    fmus += [build_description(description, tmp_path / "three", log=lambda *_: None, fmi=3)]
    python, deps = _host_venv(tmp_path)
    done = subprocess.run([str(python), "-c", SCRIPT, json.dumps([str(p) for p in fmus]), str(deps)],
                          capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    audit = json.loads(done.stdout.strip().splitlines()[-1])
    assert len(audit["finals"]) == 8 and set(audit["finals"].values()) == {11}, audit["finals"]
    assert audit["project"] == [] and audit["outside"] == [], audit
