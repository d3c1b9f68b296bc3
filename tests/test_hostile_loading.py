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

pytestmark = pytest.mark.faults


def _scenario(tmp_path: Path, fmu: Path) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f'[experiment]\nstop = 0.1\nstep = 0.01\n[instances.src]\nfmu = "{fmu}"\n', encoding="utf-8")
    return path


def _run(capsys, args):
    capsys.readouterr()
    code = main(args)
    return code, capsys.readouterr()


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
