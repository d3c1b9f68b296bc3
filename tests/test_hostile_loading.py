"""Hostile corpus, loading side: FMUs that pass the archive checks but whose library cannot be
loaded, damaged entries of the extraction cache, and FMI versions refused alike by run and inspect.

A library that cannot be loaded is a run error: summary.json with status ``error``, the instance
and the loader's (or the pre-load check's) reason; one line on stderr, exit code 2 (a failure
before initialization), no traceback. A damaged cache entry is verified before reuse and
extracted again: the run is the same as on a fresh cache.
"""

import json
import shutil
import struct
import zipfile
from pathlib import Path

import pytest

from pptc.cli import main
from pptc.master import binary, extraction
from waiting import wait_for

pytestmark = pytest.mark.faults


def _with_library(src: Path, dst: Path, change) -> Path:
    """``src`` with its Linux library replaced by ``change(bytes)``: every entry's CRC right, so the
    archive check passes."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename.startswith("binaries/linux64/") and info.filename.endswith(".so"):
                data = change(data)
            zout.writestr(info.filename, data)
    return dst


def _patched(offset: int, value: bytes):
    return lambda data: data[:offset] + value + data[offset + len(value):]


LIBRARIES = {
    "elf32": (_patched(4, b"\x01"), "wrong ELF class"),
    "big-endian": (_patched(5, b"\x02"), "byte order"),
    "aarch64": (_patched(18, struct.pack("<H", 183)), "another machine"),
    "executable": (_patched(16, struct.pack("<H", 2)), "not a shared object"),
    "half": (lambda data: data[:len(data) // 2], "truncated"),
    "header-only": (lambda data: data[:100], "truncated"),
    "no-program-headers": (_patched(56, struct.pack("<H", 0)), "no program headers"),
    "elf-magic-only": (lambda data: data[:8], "truncated"),
}


def _scenario(tmp_path: Path, fmu: Path) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstop = 0.1\nstep = 0.01\n[instances.src]\nfmu = "{fmu}"\n', encoding="utf-8")
    return path


def _run(capsys, args):
    capsys.readouterr()
    code = main(args)
    return code, capsys.readouterr()


@pytest.mark.parametrize("how", sorted(LIBRARIES))
def test_a_library_that_cannot_be_loaded_is_a_run_error_with_its_summary(tmp_path, capsys, third_party_fmus, how):
    change, words = LIBRARIES[how]
    bad = _with_library(third_party_fmus["source"], tmp_path / f"{how}.fmu", change)
    out = tmp_path / "run"
    code, (stdout, err) = _run(capsys, ["run", str(_scenario(tmp_path, bad)), "--out", str(out), "--no-figures"])
    assert code == 2, (stdout, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err + stdout, err
    assert words in err and "src" in err and "binaries/linux64/PptcTestSource.so" in err
    assert str(extraction.cache_root()) not in err          # the FMU named, not the extracted copy
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and summary["failed_instance"] == "src"
    assert words in summary["message"] and summary["failed_at_initialization"] is True
    assert (out / "results.csv").is_file()


def test_the_loaders_own_reason_reaches_the_summary(tmp_path, capsys, third_party_fmus, monkeypatch):
    """Past the pre-load check (here switched off), dlopen's refusal is the reason, in one line."""
    monkeypatch.setattr(binary, "library_problem", lambda path: None)
    bad = _with_library(third_party_fmus["source"], tmp_path / "elf32.fmu", LIBRARIES["elf32"][0])
    out = tmp_path / "run"
    code, (stdout, err) = _run(capsys, ["run", str(_scenario(tmp_path, bad)), "--out", str(out), "--no-figures"])
    summary = json.loads((out / "summary.json").read_text())
    assert code == 2 and summary["status"] == "error" and "ELFCLASS32" in summary["message"], summary["message"]
    assert "Failed to load shared library" not in summary["message"] and "Traceback" not in err
    assert str(extraction.cache_root()) not in summary["message"]


def test_the_check_passes_every_built_library(built_fmus, tmp_path):
    for path in built_fmus.values():
        with zipfile.ZipFile(path) as z:
            name = next(n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so"))
            (tmp_path / "lib.so").write_bytes(z.read(name))
        assert binary.library_problem(tmp_path / "lib.so") is None, path


def _unique(src: Path, dst: Path, tag: str) -> Path:
    """``src`` with one more entry: other bytes, so a cache folder of its own that no test has loaded
    (a library loaded in this process must not be written in place under it)."""
    shutil.copy(src, dst)
    with zipfile.ZipFile(dst, "a") as z:
        z.writestr(f"documentation/{tag}.txt", tag)
    return dst


def _cached_library(fmu: Path) -> Path:
    folder, temporary = extraction.extract(fmu)
    assert not temporary
    return next((Path(folder) / "binaries" / "linux64").glob("*.so"))


def _flipped(data: bytes) -> bytes:
    """The same bytes, one in the middle inverted: the same size, another content."""
    middle = len(data) // 2
    return data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1:]


DAMAGE = {
    "truncated": lambda lib, folder: lib.write_bytes(lib.read_bytes()[:len(lib.read_bytes()) // 3]),
    "same-size": lambda lib, folder: lib.write_bytes(_flipped(lib.read_bytes())),
    "emptied": lambda lib, folder: lib.write_bytes(b""),
    "removed": lambda lib, folder: lib.unlink(),
    "a-link": lambda lib, folder: (lib.unlink(), lib.symlink_to("/bin/true")),
    "module-removed": lambda lib, folder: next((folder / "resources").rglob("*.py")).unlink(),
    "old-mark": lambda lib, folder: (folder / ".complete").write_text(str(lib)),
    "garbage-mark": lambda lib, folder: (folder / ".complete").write_bytes(b"\xff\x00{"),
}


@pytest.mark.parametrize("how", sorted(DAMAGE))
def test_a_damaged_cache_entry_is_extracted_again(tmp_path, capsys, third_party_fmus, how):
    fmu = _unique(third_party_fmus["source"], tmp_path / "good.fmu", how)
    lib = _cached_library(fmu)                      # extracted, not loaded
    good = lib.read_bytes()
    DAMAGE[how](lib, lib.parents[2])
    assert extraction.verify(lib.parents[2]) is not None
    code, (stdout, err) = _run(capsys, ["run", str(_scenario(tmp_path, fmu)), "--out", str(tmp_path / "after"),
                                        "--no-figures", "--quiet"])
    assert code == 0 and "Traceback" not in err, err
    assert lib.read_bytes() == good and not lib.is_symlink() and extraction.verify(lib.parents[2]) is None
    code, _ = _run(capsys, ["run", str(_scenario(tmp_path, third_party_fmus["source"])), "--out",
                            str(tmp_path / "fresh"), "--no-figures", "--quiet"])
    assert (tmp_path / "after" / "results.csv").read_bytes() == (tmp_path / "fresh" / "results.csv").read_bytes()
    assert not [p for p in extraction.cache_root().iterdir() if p.name.startswith(".tmp-")]


def test_an_entry_is_hashed_once_and_again_when_a_file_changes(tmp_path, third_party_fmus, monkeypatch):
    lib = _cached_library(_unique(third_party_fmus["source"], tmp_path / "x.fmu", "hashed"))
    folder = lib.parents[2]
    hashed = []
    real = extraction._sha256
    monkeypatch.setattr(extraction, "_sha256", lambda path: (hashed.append(path), real(path))[1])
    extraction._VERIFIED.pop(str(folder), None)
    assert extraction.verify(folder) is None and hashed
    hashed.clear()
    assert extraction.verify(folder) is None and not hashed          # unchanged since: not hashed again
    verified = lib.stat().st_mtime_ns

    def clock_moved():                          # a file written now gets a later time than the verified one
        (tmp_path / "clock").write_bytes(b"")
        return (tmp_path / "clock").stat().st_mtime_ns > verified
    wait_for(clock_moved, "the file system's clock to move past the verified file's time", every=0.001)
    lib.write_bytes(_flipped(lib.read_bytes()))                       # the same size, other bytes
    assert "changed" in extraction.verify(folder)


# -- FMI versions: one check for pptc run and pptc inspect ------------------------------------------
@pytest.mark.parametrize("version", ["1.0", "4.0", "2.0beta"])
def test_inspect_refuses_an_fmi_version_as_run_does(tmp_path, capsys, monkeypatch, third_party_fmus, version):
    bad = tmp_path / "old.fmu"
    with zipfile.ZipFile(third_party_fmus["source"]) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'fmiVersion="2.0"', f'fmiVersion="{version}"'.encode())
            zout.writestr(info, data)
    lines = []
    for args in (["inspect", str(bad)], ["inspect", str(bad), "--json"],
                 ["run", str(_scenario(tmp_path, bad)), "--out", str(tmp_path / "r"), "--no-figures"]):
        code, (stdout, err) = _run(capsys, args)
        assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
        assert f"FMI version {version} is not supported" in err and "TypeError" not in err
        lines.append(err.strip().split(f"{bad}: ", 1)[1])
    assert len(set(lines)) == 1, lines                      # the same words from both commands
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("content", [b"not a zip", b""])
def test_inspect_of_a_file_that_is_no_fmu_is_one_line(tmp_path, capsys, content):
    path = tmp_path / "x.fmu"
    path.write_bytes(content)
    code, (stdout, err) = _run(capsys, ["inspect", str(path)])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "not a zip archive" in err, err


def test_a_study_over_a_library_that_cannot_be_loaded_gives_the_reason_per_point(tmp_path, capsys, third_party_fmus):
    bad = _with_library(third_party_fmus["source"], tmp_path / "elf32.fmu", LIBRARIES["elf32"][0])
    _scenario(tmp_path, bad)
    study = tmp_path / "st.toml"
    study.write_text('scenario = "s.toml"\n[[sweep]]\n[[sweep.axis]]\nparameter = "src.slope"\nvalues = [1.0, 2.0]\n')
    code, (stdout, err) = _run(capsys, ["sweep", str(study), "--out", str(tmp_path / "st"), "--no-figures"])
    assert code == 4 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert "all 2 points failed" in err and "wrong ELF class" in err
    table = (tmp_path / "st" / "points.csv").read_text()
    assert table.count("wrong ELF class") == 2 and "Traceback" not in table


def test_the_api_returns_the_load_failure_as_a_result(tmp_path, third_party_fmus):
    import pptc

    bad = _with_library(third_party_fmus["source"], tmp_path / "half.fmu", LIBRARIES["half"][0])
    result = pptc.run(_scenario(tmp_path, bad), out=tmp_path / "r")
    assert result.status == "error" and result.exit_code == 2 and "truncated" in result.summary["message"]


@pytest.mark.parametrize("how", ["elf32", "half"])
def test_an_fmi3_library_that_cannot_be_loaded_is_a_run_error_too(tmp_path, capsys, how):
    from pptc.fmubuild import VARIANTS
    from pptc.fmubuild.builder import build_fmu

    variant = next(v for v in VARIANTS if v.name == "PptcReference")
    built, _ = build_fmu(variant, tmp_path / "fmi3", fmi=3, log=lambda *_: None)
    bad = tmp_path / f"{how}3.fmu"
    with zipfile.ZipFile(built) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "binaries/x86_64-linux/PptcReference.so":
                data = LIBRARIES[how][0](data)
            zout.writestr(info.filename, data)
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstop = 0.1\nstep = 0.01\n[instances.ref]\nfmu = "{bad}"\n')
    out = tmp_path / "run"
    code, (stdout, err) = _run(capsys, ["run", str(path), "--out", str(out), "--no-figures"])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and summary["failed_call"] == "fmi3InstantiateCoSimulation"
    assert LIBRARIES[how][1] in summary["message"] and "binaries/x86_64-linux/PptcReference.so" in summary["message"]
