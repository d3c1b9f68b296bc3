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


def test_the_run_help_names_every_exit_code(capsys):
    from pptc.errors import EXIT_CODES, EXIT_ENVIRONMENT, EXIT_USAGE

    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for code in sorted(set(EXIT_CODES.values()) | {EXIT_USAGE, EXIT_ENVIRONMENT}):
        assert f"{code} " in out, code
    for command in ("sweep", "tune", "build"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert f"{EXIT_ENVIRONMENT} environment not supported" in out, command


def test_elsewhere_than_linux_x86_64_the_command_and_the_api_refuse_in_one_line():
    from pptc.errors import EXIT_ENVIRONMENT, InputError, UnsupportedEnvironmentError, check_platform

    check_platform("posix", "Linux", "x86_64")
    for system in (("nt", "Windows", "AMD64"), ("posix", "Darwin", "arm64"), ("posix", "Darwin", "x86_64"),
                   ("posix", "Linux", "aarch64")):
        with pytest.raises(UnsupportedEnvironmentError, match="Linux x86-64 only") as info:
            check_platform(*system)
        assert "\n" not in str(info.value) and f"{system[1]} {system[2]}" in str(info.value)
        assert info.value.exit_code == EXIT_ENVIRONMENT == 7 and not isinstance(info.value, InputError)
    code = ("import os, sys; import pptc.cli.process as m; os.name = 'nt'; sys.argv = ['pptc', '--version']; m.command()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 7 and done.stderr.count("\n") == 1 and "POSIX" in done.stderr and not done.stdout
    code = ("import platform, sys; import pptc.cli.process as m; platform.machine = lambda: 'arm64'; "
            "platform.system = lambda: 'Darwin'; sys.argv = ['pptc', '--version']; m.command()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 7 and done.stderr.count("\n") == 1 and "Darwin arm64" in done.stderr


def test_in_process_commands_change_no_signal_handler(tmp_path, built_fmus):
    """main() is the command without its process: the handlers are the console script's (pptc.cli.process.command)."""
    import signal

    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    study = tmp_path / "s.toml"
    study.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n[run]\nstop = 0.2\n[[sweep]]\n[[sweep.axis]]\n'
                     f'parameter = "plant.iota"\nvalues = [3.0]\n')
    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), "--quiet", "--no-figures", "--workers", "1"]) == 0
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.1", "--out", str(tmp_path / "r"),
                 "--quiet", "--no-figures"]) == 0
    assert {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} == before
