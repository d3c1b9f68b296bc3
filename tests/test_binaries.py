"""The binary workarounds fail safe: pythonfmu's and pythonfmu3's binaries are known by their
SHA-256 and anything else is refused in one line with the remedy; a changed binary is a rebuild; a run
on FMUs already built needs no binary of the builder; nothing is left unpatched without a warning that
names the FMU and the consequence; the ELF header is checked before a byte is written.

A changed or unknown binary is made by copying the builder's files and flipping one byte of the copy:
the installed package is never touched.
"""

from __future__ import annotations

import hashlib
import shutil
import tomllib
from pathlib import Path

import pytest

from pptc.cli import main
from pptc.errors import EXIT_ENVIRONMENT, UnsupportedEnvironmentError
from pptc.fmubuild import build_all, builtin_variant, toolchain
from pptc.fmubuild.builder import is_up_to_date
from pptc.fmubuild.error_status import errors_not_fatal
from pptc.fmubuild.unload_hook import is_elf_x86_64

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
TOOL = {2: "pythonfmu", 3: "pythonfmu3"}


def _copy_of_tool(tmp_path: Path, fmi: int, change=None) -> Path:
    """A copy of the builder's shipped files, its Linux binary changed by ``change(bytearray)``."""
    real = toolchain.tool(fmi)
    copy = tmp_path / f"copy_of_{real.package}"
    for path in toolchain.shipped_files(real):
        dest = copy / path.relative_to(real.folder)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, dest)
    if change is not None:
        (linux,) = [p for p in toolchain.tool(fmi).binaries if p.suffix == ".so"]
        lib = copy / linux.relative_to(real.folder)
        data = bytearray(lib.read_bytes())
        change(data)
        lib.write_bytes(bytes(data))
    return copy


def _use(monkeypatch, fmi: int, folder: Path, version: str | None = None) -> None:
    real_folder, real_tool = toolchain.tool_folder, toolchain.tool
    monkeypatch.setattr(toolchain, "tool_folder",
                        lambda package: folder if package == TOOL[fmi] else real_folder(package))
    if version is not None:
        monkeypatch.setattr(toolchain, "tool", lambda f: toolchain.Tool(TOOL[f], version, folder) if f == fmi
                            else real_tool(f))


def _flip_last_byte(data: bytearray) -> None:
    data[-1] ^= 0xFF


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_the_builders_are_pinned_to_the_releases_whose_binaries_are_known():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["dependencies"]
    for package in TOOL.values():
        (pin,) = [d.split("#")[0].strip() for d in project if d.startswith(package) and d[len(package)] in "=<>!~ "]
        assert pin == f"{package}=={toolchain.known_release(package)}"
    for fmi in TOOL:
        assert toolchain.check_binaries(fmi).version == toolchain.known_release(TOOL[fmi])   # as installed


@pytest.mark.parametrize("fmi", [2, 3])
def test_a_flipped_byte_in_the_builders_binary_is_not_up_to_date_and_refused_in_one_line(fmi, tmp_path, monkeypatch,
                                                                                         capsys):
    out = tmp_path / "fmus"
    (target,) = build_all(out, names=["PptcReference"], fmi=fmi, log=lambda *_: None)
    variant = builtin_variant("PptcReference")
    assert is_up_to_date(variant, target, fmi)
    _use(monkeypatch, fmi, _copy_of_tool(tmp_path, fmi, _flip_last_byte))
    assert not is_up_to_date(variant, target, fmi)             # the version alone would not tell
    assert is_up_to_date(variant, target, fmi, same_tool=False)
    before = target.read_bytes()
    assert main(["build", "--out", str(out), "--only", "PptcReference", "--fmi", str(fmi)]) == EXIT_ENVIRONMENT
    err = _one_line(capsys)
    package, release = TOOL[fmi], toolchain.known_release(TOOL[fmi])
    (linux,) = [p for p in toolchain.tool(fmi).binaries if p.suffix == ".so"]
    assert f"{package} {release}'s binary" in err and str(linux) in err
    assert f"pip install --force-reinstall {package}=={release}" in err
    assert (package == "pythonfmu3") == ("pythonfmu3" in err)
    assert target.read_bytes() == before                        # nothing built, nothing removed


def test_another_release_is_named_with_its_version_and_the_pip_install_that_fixes_it(tmp_path, monkeypatch):
    _use(monkeypatch, 2, _copy_of_tool(tmp_path, 2, _flip_last_byte), version="0.7.1")
    with pytest.raises(UnsupportedEnvironmentError) as info:
        build_all(tmp_path / "fmus", names=["PptcReference"], log=lambda *_: None)
    message = str(info.value)
    assert "\n" not in message and info.value.exit_code == 7
    assert "pythonfmu 0.7.1's binary is not one pptc knows" in message and "pip install pythonfmu==0.7.0" in message
    assert message.startswith(str(tmp_path))                   # the file at fault first


def test_a_binary_for_another_machine_is_never_patched_and_its_build_refused(tmp_path, monkeypatch, capsys):
    real = toolchain.tool(2)
    (linux,) = [p for p in real.binaries if p.suffix == ".so"]
    lib = bytearray(linux.read_bytes())
    for offset, value in ((0x04, 1), (0x12, 0xB7)):             # 32-bit class; AArch64
        other = bytearray(lib)
        other[offset] = value
        assert not is_elf_x86_64(bytes(other))
        assert errors_not_fatal(bytes(other)) == bytes(other)   # left as it is, nothing written
    _use(monkeypatch, 2, _copy_of_tool(tmp_path, 2, lambda data: data.__setitem__(0x12, 0xB7)))
    assert main(["build", "--out", str(tmp_path / "fmus"), "--only", "PptcReference"]) == EXIT_ENVIRONMENT
    assert "ships no Linux x86-64 binary" in _one_line(capsys)


def test_a_run_on_fmus_already_built_needs_no_binary_of_the_builder(tmp_path, monkeypatch, capsys):
    out = tmp_path / "fmus"
    monkeypatch.setenv("PPTC_FMU_DIR", str(out))
    build_all(out, names=["PptcPlantExample2", "PptcControllerN2"], log=lambda *_: None)
    copy = _copy_of_tool(tmp_path, 2)
    shutil.rmtree(copy / "resources" / "binaries")              # no binary at all
    _use(monkeypatch, 2, copy)
    assert main(["build", "--only", "PptcPlantExample2"]) == EXIT_ENVIRONMENT      # the builder is unusable
    capsys.readouterr()
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.05", "--out", str(tmp_path / "run"), "--quiet",
                 "--no-figures"]) == 0
    assert (tmp_path / "run" / "results.csv").is_file()


@pytest.mark.parametrize("fmi, folder, fatal", [(2, "win64", "fmi2Fatal"), (3, "x86_64-windows", "fmi3Fatal")])
def test_a_binary_shipped_unpatched_is_one_warning_naming_the_fmu_and_the_consequence(fmi, folder, fatal, tmp_path):
    lines = []
    build_all(tmp_path, names=["PptcReference"], fmi=fmi, log=lines.append)
    (warning,) = [line for line in lines if line.startswith("warning: ")]
    assert warning.startswith("warning: PptcReference.fmu: ") and f"binaries/{folder}/PptcReference.dll" in warning
    assert fatal in warning and "docs/interop.md" in warning
    lines.clear()
    build_all(tmp_path, names=["PptcReference"], fmi=fmi, log=lines.append)
    assert lines == [f"up to date: {tmp_path / 'PptcReference.fmu'}"]          # only a build says it


def test_several_builds_say_their_unpatched_binaries_in_one_warning(tmp_path):
    lines = []
    build_all(tmp_path, names=["PptcReference", "PptcControllerN2"], log=lines.append)
    (warning,) = [line for line in lines if line.startswith("warning: ")]
    assert warning.startswith("warning: PptcReference.fmu, PptcControllerN2.fmu: their win64 binaries (2) ship")
    assert lines[-1] == warning and "fmi2Fatal" in warning


def _container_binaries() -> dict:
    import fmpy

    root = Path(fmpy.__file__).parent / "container_fmu" / "binaries"
    return {f"binaries/{p.relative_to(root).as_posix()}": p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.suffix in (".so", ".dll", ".dylib")}


def test_the_container_binary_is_patched_only_when_known_and_the_others_are_named_in_one_warning():
    from pptc.export.container_logging import answer_debug_logging

    binaries = _container_binaries()
    (linux,) = [name for name in binaries if name.endswith(".so")]
    warnings = []
    answered = answer_debug_logging(binaries, "loop.fmu", warnings.append)
    assert answered[linux] != binaries[linux] and len(answered[linux]) == len(binaries[linux])
    assert all(answered[name] is binaries[name] for name in binaries if name != linux)
    (warning,) = warnings
    assert warning.startswith("loop.fmu: ") and linux not in warning and "fmi2Error" in warning
    assert all(name in warning for name in binaries if name != linux) and "pip install" not in warning
    changed = dict(binaries)
    changed[linux] = binaries[linux][:-1] + bytes([binaries[linux][-1] ^ 0xFF])
    warnings.clear()
    assert answer_debug_logging(changed, "loop.fmu", warnings.append)[linux] is changed[linux]
    assert linux in warnings[0] and "pip install fmpy==0.3.32" in warnings[0]
    warnings.clear()
    again = answer_debug_logging(answered, "loop.fmu", warnings.append)    # patched already: not named
    assert again[linux] == answered[linux] and linux not in warnings[0]
    assert hashlib.sha256(answered[linux]).hexdigest() != hashlib.sha256(binaries[linux]).hexdigest()


def test_export_names_the_fmu_and_its_problem_apart_and_an_unknown_binary_is_its_own_error(built_fmus, tmp_path,
                                                                                             monkeypatch, capsys):
    code = main(["export-ssp", str(SCENARIOS / "example1.toml"), "-o", str(tmp_path / "a.ssp"),
                 "--set", "plant.iota=0.2"])
    err = _one_line(capsys)
    assert code == 2 and ": instances.plant.parameters: PptcPlantExample1.fmu: refuses these values" in err
    _use(monkeypatch, 2, _copy_of_tool(tmp_path, 2, _flip_last_byte))
    assert main(["export-ssp", str(SCENARIOS / "example1.toml"), "-o", str(tmp_path / "b.ssp")]) == EXIT_ENVIRONMENT
    err = _one_line(capsys)
    assert "pythonfmu 0.7.0's binary" in err and "pip install --force-reinstall pythonfmu==0.7.0" in err
    assert not (tmp_path / "b.ssp").exists()


def test_the_command_line_says_the_warning_on_stderr_for_every_way_to_build(tmp_path, capsys):
    table = tmp_path / "profile.csv"
    table.write_text("time,value\n0,0\n1,0.5\n", encoding="utf-8")
    for args, name in ((["--only", "PptcReference"], "PptcReference"),
                       (["--reference-table", str(table), "--name", "MyProfile"], "MyProfile")):
        assert main(["build", "--out", str(tmp_path / "fmus"), *args]) == 0
        out, err = capsys.readouterr()
        assert f"built: {tmp_path / 'fmus' / name}.fmu" in out and "warning" not in out
        assert err.startswith(f"warning: {name}.fmu: binaries/win64/{name}.dll ships unpatched") and err.count("\n") == 1


def test_a_builder_shadowed_by_an_fmus_own_copy_is_refused_with_its_cause(tmp_path, monkeypatch):
    """A host that loaded an FMU in-process has the FMU's copy of pythonfmu3 (no native binaries) on
    sys.path: a build with it would make FMUs that cannot run."""
    import sys

    shadow = tmp_path / "resources" / "pythonfmu3"
    shadow.mkdir(parents=True)
    (shadow / "__init__.py").write_text("", encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path / "resources"))
    for name in [m for m in sys.modules if m == "pythonfmu3" or m.startswith("pythonfmu3.")]:
        monkeypatch.delitem(sys.modules, name)
    with pytest.raises(UnsupportedEnvironmentError, match="an FMU loaded in this process put its copy first"):
        toolchain.tool_folder("pythonfmu3")


def test_a_run_that_builds_its_fmus_says_their_unpatched_binaries_once(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PPTC_FMU_DIR", str(tmp_path / "fmus"))
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.01", "--out", str(tmp_path / "run"),
                 "--no-figures"]) == 0
    err = capsys.readouterr().err
    (warning,) = [line for line in err.splitlines() if line.startswith("warning: ")]
    assert warning.startswith("warning: PptcPlantExample2.fmu, PptcControllerN2.fmu: their win64 binaries (2) ship")
