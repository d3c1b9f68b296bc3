"""The compiled kernels' cache folder: modules named by their content, the stale ones pruned."""

from __future__ import annotations

import os

from pptc.batch.kernel import KERNEL_PREFIX, prune_cache


def _module(folder, name: str, age: float) -> None:
    path = folder / f"{name}.py"
    path.write_text("# kernel\n")
    (folder / "__pycache__").mkdir(exist_ok=True)
    cached = folder / "__pycache__" / f"{name}.law-12.py311.nbi"
    cached.write_text("index")
    for suffix in (".0123456789ab.o", ".0123456789ab.json"):       # its native object (pptc.batch.native)
        (folder / f"{name}{suffix}").write_text("object")
    when = 1_700_000_000 - age
    os.utime(path, (when, 1_600_000_000))    # the use time is the access time


def test_the_cache_keeps_the_most_recent_modules_and_drops_old_namings(tmp_path):
    current = [KERNEL_PREFIX + f"{i:020x}" for i in range(5)]
    for age, name in enumerate(current):
        _module(tmp_path, name, age)
    _module(tmp_path, KERNEL_PREFIX + "v3_0123456789abcdef0123", 0.5)     # an older printer's naming
    (tmp_path / "unrelated.py").write_text("kept")

    removed = prune_cache(tmp_path, keep=3)

    assert sorted(removed) == sorted(current[3:] + [KERNEL_PREFIX + "v3_0123456789abcdef0123"])
    left = sorted(p.stem for p in tmp_path.glob(KERNEL_PREFIX + "*.py"))
    assert left == sorted(current[:3])
    assert sorted(p.name.split(".")[0] for p in (tmp_path / "__pycache__").iterdir()) == sorted(current[:3])
    assert sorted(p.name.split(".")[0] for p in tmp_path.glob("*.o")) == sorted(current[:3])
    assert sorted(p.name.split(".")[0] for p in tmp_path.glob("*.json")) == sorted(current[:3])
    assert (tmp_path / "unrelated.py").read_text() == "kept"


def test_pruning_an_empty_or_missing_cache_removes_nothing(tmp_path):
    assert prune_cache(tmp_path) == []
    assert prune_cache(tmp_path / "absent") == []


# --- a damaged or unusable cache (issue 33, item 1): a real batch study through the command line ---

import csv  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from pptc.batch import kernel  # noqa: E402

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

needs_kernels = pytest.mark.skipif(not kernel.available(), reason="numba missing or PPTC_BATCH_KERNELS=0")

DAMAGE = {"garbage": lambda data: b"\x80\x05garbage, not the file" * 7, "truncated": lambda data: data[:10],
          "empty": lambda data: b""}


def _study(folder: Path) -> Path:
    path = folder / "short.toml"
    path.write_text(f'name = "short"\nscenario = "{SCENARIOS / "example2.toml"}"\n[run]\nstop = 0.067\n'
                    'engine = "batch"\n[[montecarlo]]\nname = "draws"\nsamples = 12\nseed = 3\n'
                    '[[montecarlo.axis]]\nparameter = "plant.hbar"\nlow = 0.7\nhigh = 1.3\nrelative = true\n')
    return path


def _sweep(study: Path, out: Path, cache: Path, tmp: Path):
    """``pptc sweep`` of ``study`` with the kernel cache under ``cache`` and the temp folder ``tmp``:
    (exit code, stderr, the rows of points.csv without their wall times)."""
    tmp.mkdir(exist_ok=True)
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "TMPDIR": str(tmp)}
    done = subprocess.run([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--out", str(out), "--quiet",
                           "--no-figures", "--workers", "1"], env=env, capture_output=True, text=True, timeout=600)
    rows = []
    if (out / "points.csv").is_file():
        with open(out / "points.csv", newline="") as f:
            rows = [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]
    return done.returncode, done.stderr, rows


@pytest.fixture(scope="module")
def clean(built_fmus, tmp_path_factory):
    """A kernel cache filled by one run of the short study, and that run's rows."""
    here = tmp_path_factory.mktemp("clean-cache")
    study = _study(here)
    code, err, rows = _sweep(study, here / "out", here / "cache", here / "tmp")
    assert code == 0, err
    assert len(rows) == 12 and all(r["status"] == "ok" for r in rows)
    return study, here / "cache", rows


def _entries(cache: Path, kind: str) -> list[Path]:
    folder = cache / "pptc-fmu" / "kernels"
    if kind in ("nbi", "nbc"):      # numba's cache files of an engine before, beside the module's
        (folder / "__pycache__").mkdir(exist_ok=True)
        name = next(folder.glob(kernel.KERNEL_PREFIX + "*.py")).stem
        path = folder / "__pycache__" / f"{name}.block-9.py311.{'nbi' if kind == 'nbi' else '1.nbc'}"
        path.write_bytes(b"\x80\x05\x95" + b"\x00" * 40)
        return [path]
    return sorted(folder.glob(kernel.KERNEL_PREFIX + f"*.{kind}"))


@needs_kernels
@pytest.mark.parametrize("kind,damage", [("o", "garbage"), ("o", "truncated"), ("o", "empty"), ("json", "truncated"),
                                         ("json", "garbage"), ("py", "garbage"), ("nbi", "garbage"),
                                         ("nbi", "truncated"), ("nbi", "empty"), ("nbc", "garbage"),
                                         ("nbc", "truncated"), ("nbc", "empty")])
def test_a_damaged_cache_entry_is_set_aside_and_the_study_runs_as_with_a_clean_cache(clean, tmp_path, kind, damage):
    study, clean_cache, rows = clean
    cache = tmp_path / "cache"
    shutil.copytree(clean_cache, cache)
    entries = _entries(cache, kind)
    assert entries
    for path in entries:
        path.write_bytes(DAMAGE[damage](path.read_bytes()))

    code, err, got = _sweep(study, tmp_path / "out", cache, tmp_path / "tmp")

    assert code == 0, err
    assert "Traceback" not in err
    assert got == rows
    said = [line for line in err.splitlines() if "kernel cache" in line]
    assert len(said) == 1 and "set aside as" in said[0] and entries[0].name in said[0], err
    for path in entries:            # set aside, not deleted
        assert path.with_name(path.name + ".damaged").is_file()
    again = _sweep(study, tmp_path / "again", cache, tmp_path / "tmp")      # rebuilt: a rerun says nothing
    assert again[0] == 0 and again[2] == rows and "kernel cache" not in again[1], again[1]


@needs_kernels
def test_an_unusable_cache_folder_compiles_in_a_temporary_folder_and_removes_it(clean, tmp_path):
    study, _, rows = clean
    cache = tmp_path / "cache"
    (cache / "pptc-fmu").mkdir(parents=True)
    (cache / "pptc-fmu" / "kernels").write_text("a file where the cache folder goes")

    code, err, got = _sweep(study, tmp_path / "out", cache, tmp_path / "tmp")

    assert code == 0, err
    assert got == rows and "Traceback" not in err and ".tmp" not in err
    assert [line for line in err.splitlines() if "kernel cache cannot be used" in line], err
    assert list((tmp_path / "tmp").iterdir()) == []        # no pptc-kernels-* left


@needs_kernels
def test_a_cache_folder_that_refuses_writes_is_not_a_user_error(tmp_path, monkeypatch):
    """A read-only cache (this test may run as root, whom no mode stops: the writes are refused here)."""
    from pptc.fmubuild.variants import builtin_variant
    from pptc.plant import parse_description

    variant = builtin_variant("PptcPlantExample2")
    desc = parse_description(dict(variant.config)["description"], variant.name)
    cache = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))
    monkeypatch.setattr(kernel.tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    real = Path.write_bytes

    def refused(self, data):
        if str(self).startswith(str(cache)):
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", refused)
    monkeypatch.setattr(kernel, "_LOADED", {})
    said: list = []
    monkeypatch.setattr(kernel, "say", said.append)

    block = kernel.block_kernels(2, 3, desc)

    assert block.W_ROWS > 0 and callable(block.block)
    assert len(said) == 1 and "cannot be used" in said[0] and "Permission denied" in said[0], said
    assert ".tmp" not in said[0] and str(cache / "pptc-fmu" / "kernels") in said[0]
    assert list((tmp_path / "tmp").iterdir()) == []
