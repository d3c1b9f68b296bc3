"""FMU archives are untrusted: refused before extraction, with a clear reason."""

import stat
import zipfile

import pytest

from pptc.cli import main
from pptc.errors import UnsafeFmuError
from pptc.master.archive import check_fmu_archive


def _copy(src, dst, drop=(), add=(), replace=None):
    """Copy an FMU, dropping entries, adding (name, bytes or ZipInfo+bytes) and replacing contents."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            if any(info.filename.startswith(d) for d in drop):
                continue
            data = zin.read(info.filename)
            if replace and info.filename in replace:
                data = replace[info.filename](data)
            zout.writestr(info, data)
        for item in add:
            zout.writestr(*item)
    return dst


def _symlink_info(name):
    info = zipfile.ZipInfo(name)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return info


@pytest.fixture
def plant(built_fmus):
    return built_fmus["PptcPlantExample2"]


def test_the_built_fmus_pass(built_fmus):
    for path in built_fmus.values():
        assert check_fmu_archive(path).fmiVersion == "2.0"


@pytest.mark.parametrize("make, words", [
    (lambda src, dst: _copy(src, dst, add=[("/etc/evil.txt", b"x")]), ["absolute path"]),
    (lambda src, dst: _copy(src, dst, add=[("resources/../../evil.txt", b"x")]), ["outside the archive"]),
    (lambda src, dst: _copy(src, dst, add=[("C:/evil.txt", b"x")]), ["absolute path"]),
    (lambda src, dst: _copy(src, dst, add=[(_symlink_info("resources/link"), b"/etc/passwd")]), ["symbolic link"]),
    (lambda src, dst: _copy(src, dst, drop=["modelDescription.xml"]), ["no modelDescription.xml"]),
    (lambda src, dst: _copy(src, dst, drop=["binaries/linux64"]), ["no binary for this platform", "win64"]),
    (lambda src, dst: _copy(src, dst, replace={"modelDescription.xml": lambda b: b.replace(b'fmiVersion="2.0"',
                                                                                           b'fmiVersion="1.0"')}),
     ["FMI version 1.0"]),
    (lambda src, dst: _copy(src, dst, replace={"modelDescription.xml": lambda b: b.replace(b"<CoSimulation",
                                                                                           b"<ModelExchange")}),
     ["not a co-simulation FMU"]),
    (lambda src, dst: _copy(src, dst, replace={"modelDescription.xml": lambda b: b[:200]}), ["unreadable"]),
    (lambda src, dst: (dst.write_bytes(b"this is not a zip"), dst)[1], ["not a zip archive"]),
])
def test_refused_archives(tmp_path, plant, make, words):
    bad = make(plant, tmp_path / "bad.fmu")
    with pytest.raises(UnsafeFmuError) as info:
        check_fmu_archive(bad)
    for w in words:
        assert w in str(info.value)


def test_size_limit(plant):
    with pytest.raises(UnsafeFmuError, match="exceeds the limit of 1000 bytes"):
        check_fmu_archive(plant, max_bytes=1000)


def test_refused_archive_through_pptc_run(tmp_path, plant, built_fmus, capsys):
    _copy(plant, tmp_path / "evil.fmu", add=[("resources/../../evil.txt", b"x")])
    scenario = tmp_path / "s.toml"
    scenario.write_text('[experiment]\nstop = 0.01\nstep = 1e-3\n[instances.p]\nfmu = "evil.fmu"\n')
    assert main(["run", str(scenario), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "evil.fmu" in err and "outside the archive" in err and err.count("\n") == 1
    assert not (tmp_path.parent / "evil.txt").exists()
