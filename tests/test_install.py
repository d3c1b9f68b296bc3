"""A non-editable install, as a new user makes it: one import name (pptc), the scenarios run from an
empty folder, and nothing is ever written under site-packages (the FMUs go to the per-user cache)."""

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("install")]


def _tree(folder: Path) -> dict:
    """Every file under ``folder`` with its size and content hash."""
    out = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            out[str(path.relative_to(folder))] = (path.stat().st_size, hashlib.sha256(path.read_bytes()).hexdigest())
    return out


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The project's wheel, built from this checkout without network (this environment's setuptools)."""
    out = tmp_path_factory.mktemp("wheel")
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
                           "-w", str(out), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    (path,) = out.glob("pptc_fmu-*.whl")
    return path


def test_the_wheel_installs_one_import_name(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith((".dist-info", ".data"))}
    assert tops == {"pptc"}
    for package in ("plant", "controller", "reference", "fmus"):
        assert f"pptc/{package}/__init__.py" in names
    assert "pptc/plant/examples/example1.toml" in names
    assert not [n for n in names if n.endswith(".fmu")]


def test_a_fresh_venv_runs_example1_from_an_empty_folder_and_site_packages_stays_as_installed(tmp_path, wheel):
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    # the dependencies from this environment (no download): its site-packages after the venv's own
    (purelib / "_pptc_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    installed = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet",
                                "--disable-pip-version-check", "--target", str(purelib), str(wheel)],
                               capture_output=True, text=True, timeout=600)
    assert installed.returncode == 0, installed.stderr[-3000:]
    before = _tree(purelib)
    work, home = tmp_path / "work", tmp_path / "home"
    work.mkdir()
    home.mkdir()
    shutil.copy(ROOT / "scenarios" / "example1.toml", work)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PPTC_")}
    env.update(HOME=str(home), XDG_CACHE_HOME=str(home / ".cache"), PYTHONDONTWRITEBYTECODE="",
               PATH=os.pathsep.join([str(venv / "bin"), env.get("PATH", "")]))
    env.pop("PYTHONDONTWRITEBYTECODE")
    where = subprocess.run([str(python), "-c", "import pptc, pptc.plant; print(pptc.__file__); print(pptc.plant.__file__)"],
                           capture_output=True, text=True, cwd=work, env=env, timeout=120)
    assert where.returncode == 0, where.stderr
    assert all(line.startswith(str(purelib)) for line in where.stdout.split())
    for top in ("plant", "controller", "reference", "fmus"):
        absent = subprocess.run([str(python), "-c", f"import {top}"], capture_output=True, cwd=work, env=env)
        assert absent.returncode != 0, f"'import {top}' finds something in the fresh venv"
    run = subprocess.run([str(python), "-m", "pptc.cli", "run", "example1.toml", "--stop", "1"], capture_output=True,
                         text=True, cwd=work, env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    cache = home / ".cache" / "pptc-fmu"
    said = [line for line in run.stdout.splitlines() if line.startswith("FMUs are built into")]
    assert len(said) == 1 and str(cache) in said[0]
    assert sorted(p.name for p in cache.rglob("*.fmu")) == ["PptcControllerN3.fmu", "PptcPlantExample1.fmu"]
    assert (work / "runs" / "example1" / "results.csv").is_file() and (work / "runs" / "example1" /
                                                                       "error_funnel.png").is_file()
    again = subprocess.run([str(python), "-m", "pptc.cli", "run", "example1.toml", "--stop", "1", "--quiet"],
                           capture_output=True, text=True, cwd=work, env=env, timeout=600)
    assert again.returncode == 0 and "FMUs are built into" not in again.stdout
    assert _tree(purelib) == before, "something was written under site-packages"
