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
