"""The extraction cache (pptc.master.extraction): one folder per archive content, reused, complete,
bounded, and a temporary folder where the cache cannot be used."""

import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from pptc.cli import main
from pptc.master import extraction
from pptc.master.archive import check_fmu_archive

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("PPTC_EXTRACT_DIR", str(folder))
    return folder


def _copy_with(path: Path, target: Path, name: str, data: bytes) -> Path:
    """``path`` with one more entry: other bytes, the same FMU."""
    shutil.copy(path, target)
    with zipfile.ZipFile(target, "a") as z:
        z.writestr(name, data)
    return target


def test_the_same_bytes_share_one_folder_and_other_bytes_get_their_own(tmp_path, cache, built_fmus):
    path = built_fmus["PptcPlantExample2"]
    first, temporary = extraction.extract(path)
    assert not temporary and Path(first).parent == cache and (Path(first) / "modelDescription.xml").is_file()
    stamp = (Path(first) / "modelDescription.xml").stat().st_mtime_ns
    again, _ = extraction.extract(shutil.copy(path, tmp_path / "copy.fmu"))       # the same bytes elsewhere
    assert again == first and (Path(first) / "modelDescription.xml").stat().st_mtime_ns == stamp
    other, _ = extraction.extract(_copy_with(path, tmp_path / "other.fmu", "documentation/x.txt", b"x"))
    assert other != first and (Path(other) / "documentation" / "x.txt").read_bytes() == b"x"
    extraction.release(first, False)
    assert Path(first).is_dir()                     # a cached folder stays


def test_a_run_compiles_the_fmus_modules_once(tmp_path, cache, built_fmus):
    """The first extraction leaves bytecode beside the FMU's modules (PYTHONDONTWRITEBYTECODE or not);
    the second run uses it and writes nothing."""
    for k in (1, 2):
        done = subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(SCENARIOS / "example2.toml"), "--stop",
                               "0.1", "--out", str(tmp_path / f"r{k}"), "--quiet", "--no-figures"],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        caches = sorted(cache.rglob("*.pyc"))
        if k == 1:
            first = {p: p.stat().st_mtime_ns for p in caches}
    assert first and {p: p.stat().st_mtime_ns for p in caches} == first
    assert (tmp_path / "r1" / "results.csv").read_bytes() == (tmp_path / "r2" / "results.csv").read_bytes()


def test_processes_extracting_at_once_end_with_one_whole_folder(tmp_path, cache, built_fmus):
    path = built_fmus["PptcControllerN3"]
    code = ("import sys; from pptc.master import extraction; folder, _ = extraction.extract(sys.argv[1]); "
            "print(folder)")
    procs = [subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True)
             for _ in range(4)]
    folders = {p.communicate(timeout=120)[0].strip() for p in procs}
    assert all(p.returncode == 0 for p in procs) and len(folders) == 1
    assert [p.name for p in cache.iterdir()] == [Path(folders.pop()).name]
    check_fmu_archive(path)


def test_what_a_dead_process_left_and_old_folders_go(tmp_path, cache, built_fmus, monkeypatch):
    paths = [built_fmus["PptcPlantExample2"], built_fmus["PptcReference"]]
    old, _ = extraction.extract(paths[0])
    week_ago = time.time() - 40 * 86400
    os.utime(Path(old) / ".complete", (week_ago, week_ago))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    half = cache / f".tmp-{dead}-abcdef12"
    (half / "resources").mkdir(parents=True)
    mine = cache / f".tmp-{os.getpid()}-abcdef12"
    mine.mkdir()
    extraction.extract(paths[1])                    # a new folder: the cache is tidied
    assert not Path(old).exists() and not half.exists() and mine.exists()


def test_beyond_its_size_the_least_recently_used_folders_go(tmp_path, cache, built_fmus, monkeypatch):
    monkeypatch.setattr(extraction, "KEEP_FOLDERS", 2)
    base = built_fmus["PptcReference"]
    folders = [extraction.extract(_copy_with(base, tmp_path / f"{k}.fmu", f"documentation/{k}", b"x"))[0]
               for k in range(3)]
    two_days_ago = time.time() - 2 * 86400
    for k, folder in enumerate(folders):
        os.utime(Path(folder) / ".complete", (two_days_ago + k, two_days_ago + k))
    extraction.extract(_copy_with(base, tmp_path / "new.fmu", "documentation/new", b"x"))
    assert [Path(f).exists() for f in folders] == [False, False, True]


def test_without_a_usable_cache_the_extraction_is_temporary(tmp_path, monkeypatch, built_fmus):
    (tmp_path / "file").write_text("x")
    monkeypatch.setenv("PPTC_EXTRACT_DIR", str(tmp_path / "file" / "cache"))
    folder, temporary = extraction.extract(built_fmus["PptcReference"])
    assert temporary and (Path(folder) / "modelDescription.xml").is_file()
    extraction.release(folder, temporary)
    assert not Path(folder).exists()
    out = tmp_path / "run"                           # a whole run so
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.1", "--out", str(out), "--quiet",
                 "--no-figures"]) == 0
