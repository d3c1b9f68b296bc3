"""The command line's rough edges: --version, plain --help, a subcommand's own usage, summary labels."""

import subprocess
import sys
from pathlib import Path

import pytest

import pptc
from pptc.cli import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"pptc {pptc.__version__} (Python ") and "fmpy" in out and "pythonfmu" in out


def test_help_has_no_restructuredtext_markup(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "``" not in out and "::" not in out and "plot" in out and "compare" in out


def test_a_stray_argument_prints_the_subcommands_usage(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", str(SCENARIOS / "example1.toml"), "--set", "controller.k1", "3"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: pptc run ") and "--set controller.k1=3" in err


def test_summary_of_a_short_run(tmp_path, built_fmus):
    done = subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(SCENARIOS / "example1.toml"), "--stop", "0.02",
                           "--out", str(tmp_path / "r"), "--no-figures"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0
    assert "RMS e1 last 0.02 s" in done.stdout and "last 10 s" not in done.stdout
    assert "- Hz" not in done.stdout and "no dominant frequency" in done.stdout
