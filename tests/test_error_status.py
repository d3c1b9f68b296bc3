"""pptc/fmubuild/error_status.py: the checked patch that makes a Python exception fmi2Error (fmi3Error) with
the instance kept; what it does to an FMU's behaviour is tested in tests/test_error_message.py."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from pptc.fmubuild.error_status import KNOWN_BINARIES, errors_not_fatal
from pptc.fmubuild.unload_hook import without_unload_hook
from pptc.errors import UnsupportedEnvironmentError


def _shipped(package: str) -> bytes:
    import importlib

    root = Path(importlib.import_module(package).__file__).parent / "resources" / "binaries"
    (lib,) = [p for p in root.glob("*/*.so")]
    return lib.read_bytes()


@pytest.mark.parametrize("package", ["pythonfmu", "pythonfmu3"])
def test_the_shipped_binary_changes_at_the_listed_instructions_only(package):
    lib = _shipped(package)
    patched = errors_not_fatal(lib)
    changed = [i for i, (a, b) in enumerate(zip(lib, patched)) if a != b]
    assert len(patched) == len(lib) and changed
    (_, patches), = [v for v in KNOWN_BINARIES.values() if v[0].split()[0] == package]
    allowed = {at + k for at, _, new in patches for k in range(len(new))}
    assert set(changed) <= allowed
    assert errors_not_fatal(patched) is patched            # recognised as done, not patched twice


def test_other_binaries_are_left_or_refused():
    assert errors_not_fatal(b"MZ\x90\x00 a Windows DLL") == b"MZ\x90\x00 a Windows DLL"
    lib = bytearray(_shipped("pythonfmu"))
    lib[-1] ^= 0xFF                                          # another build: unknown, so refused
    with pytest.raises(UnsupportedEnvironmentError, match="pythonfmu 0.7.0, pythonfmu3 0.3.4"):
        errors_not_fatal(bytes(lib))


def test_a_built_fmu_ships_both_patches(built_fmus):
    with zipfile.ZipFile(built_fmus["PptcPlantExample1"]) as z:
        (name,) = [n for n in z.namelist() if n.startswith("binaries/") and n.endswith(".so")]
        shipped = z.read(name)
    assert shipped == without_unload_hook(errors_not_fatal(_shipped("pythonfmu")))


def test_fmi3_enter_initialization_mode_passes_the_start_time_by_one_byte():
    """pptc/fmubuild/start_time.py: fmi3EnterInitializationMode's call of slot 1 (EnterInitializationMode)
    becomes one of slot 0 (SetupExperiment, which takes the same arguments): one byte, once; pythonfmu's
    FMI 2.0 binary has no such function and is left alone; other code there is refused."""
    from pptc.fmubuild.start_time import passes_start_time, passes_start_time_already
    from pptc.fmubuild.unload_hook import symbol_offset

    lib = errors_not_fatal(_shipped("pythonfmu3"))
    assert passes_start_time_already(lib) is False
    patched = passes_start_time(lib)
    at = symbol_offset(lib, b"fmi3EnterInitializationMode")
    assert [i for i, (a, b) in enumerate(zip(lib, patched)) if a != b] == [at + 13]
    assert lib[at + 11:at + 14] == bytes.fromhex("ff5008") and patched[at + 11:at + 14] == bytes.fromhex("ff5000")
    assert passes_start_time_already(patched) is True and passes_start_time(patched) is patched
    fmi2 = _shipped("pythonfmu")
    assert passes_start_time_already(fmi2) is None and passes_start_time(fmi2) is fmi2
    other = bytearray(lib)
    other[at] ^= 0xFF
    with pytest.raises(UnsupportedEnvironmentError, match="fmi3EnterInitializationMode"):
        passes_start_time(bytes(other))


def test_a_built_fmi3_fmu_ships_the_three_patches(tmp_path):
    from pptc.fmubuild import build_all
    from pptc.fmubuild.start_time import honours_start_time, passes_start_time

    (path,) = build_all(tmp_path, names=["PptcReference"], fmi=3, log=lambda *_: None)
    with zipfile.ZipFile(path) as z:
        shipped = z.read("binaries/x86_64-linux/PptcReference.so")
    assert shipped == without_unload_hook(passes_start_time(errors_not_fatal(_shipped("pythonfmu3"))))
    assert honours_start_time(path, "PptcReference") and not honours_start_time(path, "Other")
