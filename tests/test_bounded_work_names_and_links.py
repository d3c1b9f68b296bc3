"""Bounded work, FMU names of shipped modules, reserved names, links, closed streams, damaged run folders."""

import os
from pathlib import Path

import pytest

from pptc.cli import main
from pptc.controller.parameters import MAX_WEIGHTS, ControllerParameters

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.mark.parametrize("n, m", [(3, 3), (8, 3), (8, 5)])
def test_the_weights_are_counted_as_the_law_builds_them(n, m):
    from pptc.controller.law import make_bases

    p = ControllerParameters(k=(2.0,) * n, r=(1.0,) * n, m=m)
    assert p.weights == sum(b.size for b in make_bases(p)) <= MAX_WEIGHTS


@pytest.mark.parametrize("changes, words", [
    ({"m": 200}, ["m (MTN order) = 200", "1394200 adaptive weights", f"at most {MAX_WEIGHTS}"]),
    ({"approximator": "rbf", "rbf_centres": (40, 40, 40)}, ["rbf_centres = [40, 40, 40]", "65640 adaptive weights"]),
])
def test_a_basis_too_large_is_refused_before_anything_is_built(changes, words):
    with pytest.raises(ValueError) as info:
        ControllerParameters(k=(2.0,) * 3, r=(1.0,) * 3, **changes)
    assert all(w in str(info.value) for w in words) and "\n" not in str(info.value)


def test_pptc_run_with_a_huge_mtn_order_is_one_line_and_exit_2(tmp_path, built_fmus, capsys):
    """Before: --set controller.m=200 reached 5.7 GB before a MemoryError."""
    code = main(["run", str(SCENARIOS / "example1.toml"), "--set", "controller.m=200", "--out", str(tmp_path / "r"),
                 "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "m (MTN order) = 200" in err and f"at most {MAX_WEIGHTS}" in err


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmu_names_that_are_the_names_of_shipped_modules_build_working_fmus(tmp_path, fmi):
    """A description named like a module the FMU ships (``core``, ``plant``, ``plant_fmu``: once
    "No child class of Fmi2Slave found") and a reference table named ``reference`` or ``core``
    build, validate and run through fmpy."""
    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    from pptc.fmubuild import build_description, build_reference_table

    out = tmp_path / "fmus"
    for name in ("core", "plant", "Plant", "plant_fmu"):
        path = tmp_path / f"{name}.toml"
        path.write_text(f'name = "{name}"\nf = ["0", "-x2"]\nx0 = [0, 1]\n')
        fmu = build_description(path, out, log=lambda *_: None, fmi=fmi)
        assert validate_fmu(str(fmu)) == []
        res = simulate_fmu(str(fmu), stop_time=0.1, step_size=1e-3)
        assert res["x2"][-1] == pytest.approx(2.718281828459045 ** -0.1, rel=1e-9), name
    table = tmp_path / "t.csv"
    table.write_text("time,value\n0,0\n1,1\n")
    for name in ("reference", "core"):
        fmu, _ = build_reference_table(table, name, tmp_path / f"ref-{name}", fmi=fmi)
        res = simulate_fmu(str(fmu), stop_time=0.5, step_size=1e-2)
        assert res["yr"][-1] == pytest.approx(0.5), name


def test_a_plant_parameter_named_time_is_refused_at_the_description(tmp_path):
    """An FMI 3.0 FMU has its own variable ``time``: a parameter of that name gave two variables
    called time (fmpy's validation: "not unique")."""
    from pptc.plant import DescriptionError, parse_description

    with pytest.raises(DescriptionError) as info:
        parse_description({"name": "P", "f": ["0", "-time*x2"], "parameters": {"time": 1.0}}, "p.toml")
    assert info.value.where == "parameters.time" and "reserved" in str(info.value)


def test_no_file_of_a_run_a_plot_or_a_compare_is_written_through_a_link(tmp_path, built_fmus):
    """Links planted in the folders (the run overwrote a link's target outside its folder,
    without --force; plot and compare wrote their PNGs and compare.csv through links): each file
    replaces the link, and no target outside changes."""
    outside = tmp_path / "outside"
    outside.mkdir()

    def plant(folder, names):
        folder.mkdir(parents=True, exist_ok=True)
        for name in names:
            target = outside / f"{folder.name}-{name.lstrip('.')}"
            target.write_text("keep")
            (folder / name).symlink_to(target)

    run = tmp_path / "run"
    plant(run, ["scenario.toml", "provenance.json", ".provenance.json.tmp"])
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.3", "--out", str(run), "--quiet"]) == 0
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.3", "--out", str(tmp_path / "run2"),
                 "--quiet", "--no-figures"]) == 0
    for p in run.glob("*.png"):                     # plot writes into the run folder
        p.unlink()
    plant(run, ["tracking.png", "error_funnel.png"])
    assert main(["plot", str(run)]) == 0
    compare = tmp_path / "compare"
    plant(compare, ["compare.csv", "compare.png"])
    assert main(["compare", str(run), str(tmp_path / "run2"), "--out", str(compare)]) == 0
    assert sorted(p.read_text() for p in outside.iterdir()) == ["keep"] * 7
    for folder, name in [(run, "scenario.toml"), (run, "provenance.json"), (run, "tracking.png"),
                         (run, "error_funnel.png"), (compare, "compare.csv"), (compare, "compare.png")]:
        assert (folder / name).is_file() and not (folder / name).is_symlink(), name
    assert (run / "provenance.json").read_text().startswith("{")


def test_a_command_started_with_stdout_closed_keeps_its_exit_code(tmp_path, built_fmus):
    """``pptc run ... >&-`` gave an AttributeError traceback at the exit."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(SCENARIOS / "example2.toml"), "--stop", "0.1",
                           "--out", str(tmp_path / "r"), "--quiet", "--no-figures"],
                          stderr=subprocess.PIPE, text=True, timeout=300, preexec_fn=lambda: os.close(1))
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert (tmp_path / "r" / "summary.json").is_file()


def test_a_rerun_with_a_rebuilt_fmu_says_so(tmp_path, built_fmus, capsys):
    """``pptc run RUN/scenario.toml`` after an FMU it names was rebuilt exited 0 with a different
    results.csv and no word: a warning line naming the instance and summary.json's
    ``warnings``; the same FMUs give no warning."""
    import json
    import shutil

    fmu = tmp_path / "Plant2.fmu"
    shutil.copy(built_fmus["PptcPlantExample2"], fmu)
    scenario = tmp_path / "s.toml"
    scenario.write_text((SCENARIOS / "example2.toml").read_text().replace('fmu = "PptcPlantExample2"',
                                                                          f'fmu = "{fmu}"'))
    first = tmp_path / "first"
    assert main(["run", str(scenario), "--stop", "0.1", "--out", str(first), "--quiet", "--no-figures"]) == 0
    capsys.readouterr()
    again = tmp_path / "again"
    assert main(["run", str(first / "scenario.toml"), "--out", str(again), "--quiet", "--no-figures"]) == 0
    assert "is not the FMU" not in capsys.readouterr().err
    assert json.loads((again / "summary.json").read_text())["warnings"] == []
    import zipfile

    with zipfile.ZipFile(fmu, "a") as z:          # "rebuilt": other bytes under that name
        z.writestr("documentation/rebuilt.txt", "rebuilt")
    third = tmp_path / "third"
    main(["run", str(first / "scenario.toml"), "--out", str(third), "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert "instances.plant: Plant2.fmu is not the FMU the run in" in err
    assert any("is not the FMU" in w for w in json.loads((third / "summary.json").read_text())["warnings"])


@pytest.mark.parametrize("args", [["run", str(SCENARIOS / "example2.toml"), "--stop", "0.1"],
                                  ["sweep", str(SCENARIOS / "study-robustness-example2.toml")]],
                         ids=["run", "sweep"])
def test_a_time_limit_beyond_what_a_wait_takes_is_one_line(tmp_path, capsys, args):
    """``--time-limit 1e300`` gave an OverflowError traceback (and hidden work folders) in a study,
    and ``pptc run --time-limit 1e10`` an "Exception in thread"."""
    out = tmp_path / "out"
    assert main(args + ["--time-limit", "1e300", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--time-limit 1e+300: must be at most 1e+09 seconds" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_study_time_limit_beyond_the_bound_names_the_key(tmp_path, capsys):
    study = tmp_path / "s.toml"
    study.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n[run]\ntime_limit = 1e300\n[[sweep]]\n'
                     f'[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [3.0]\n')
    assert main(["sweep", str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "run.time_limit" in err and "at most 1e+09 seconds" in err


def test_what_a_killed_build_left_is_removed_by_the_next_one(tmp_path):
    """SIGKILL during ``pptc build --plant`` left ``.Name.<pid>.partial.fmu`` in the FMU folder and
    ``pptc_build_*`` in the temporary folder, never removed."""
    import subprocess
    import sys
    import tempfile

    from pptc.fmubuild import build_description

    desc = tmp_path / "Killed.toml"
    desc.write_text('name = "Killed"\nf = ["0", "-x2"]\n')
    out = tmp_path / "fmus"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()                                          # a pid that is certainly gone
    partial = out / f".Killed.{dead.pid}.partial.fmu"
    partial.write_bytes(b"not a zip")
    staged = Path(tempfile.gettempdir()) / f"pptc_build_{dead.pid}_leftover"
    staged.mkdir(exist_ok=True)
    alive = out / f".Killed.{os.getppid()}.partial.fmu"     # a live process's (this one's parent): kept
    alive.write_bytes(b"")
    build_description(desc, out, log=lambda *_: None)
    assert not partial.exists() and not staged.exists() and alive.exists()
    assert (out / "Killed.fmu").is_file()


def test_a_newline_in_the_scenario_path_keeps_the_rerun_working(tmp_path, built_fmus):
    """A newline in the scenario's path broke the ``# from`` comment of RUN/scenario.toml, so the
    rerun failed; the comment now quotes such a path, and the rerun gives the same bytes."""
    import shutil

    scenario = tmp_path / "new\nline.toml"
    shutil.copy(SCENARIOS / "example2.toml", scenario)
    first, again = tmp_path / "first", tmp_path / "again"
    assert main(["run", str(scenario), "--stop", "0.1", "--out", str(first), "--quiet", "--no-figures"]) == 0
    assert (first / "scenario.toml").read_text().splitlines()[1] == f"# from {json_string(str(scenario))}"
    assert main(["run", str(first / "scenario.toml"), "--out", str(again), "--quiet", "--no-figures"]) == 0
    assert (first / "results.csv").read_bytes() == (again / "results.csv").read_bytes()


def json_string(text):
    import json

    return json.dumps(text, ensure_ascii=False)


def test_a_path_that_is_not_utf8_is_refused_before_a_folder_is_made(tmp_path, built_fmus, capsys):
    """A non-UTF-8 byte in the scenario's path gave a UnicodeEncodeError traceback and a half-written
    run folder."""
    import shutil

    scenario = Path(os.fsdecode(bytes(tmp_path) + b"/bad\xff.toml"))
    shutil.copy(SCENARIOS / "example2.toml", scenario)
    out = tmp_path / "r"
    assert main(["run", str(scenario), "--stop", "0.1", "--out", str(out), "--quiet", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "not UTF-8 text" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_a_deleted_working_folder_is_one_line_before_a_folder_is_made(tmp_path, built_fmus):
    """A deleted working folder with an absolute --out said "No such file or directory", naming
    nothing, and left a header-only results.csv."""
    import subprocess
    import sys

    gone, out = tmp_path / "gone", tmp_path / "r"
    gone.mkdir()
    code = (f"import os, sys; os.chdir({str(gone)!r}); os.rmdir({str(gone)!r}); "
            f"sys.argv = ['pptc', 'run', {str(SCENARIOS / 'example2.toml')!r}, '--stop', '0.1', '--out', {str(out)!r}, "
            f"'--quiet', '--no-figures']; from pptc.cli.process import command; command()")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 2 and "working folder" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("scenario, setting, words", [
    ("example2.toml", "plant.max_substep=1e-300", ["--set plant.max_substep=1e-300", "plant.max_substep = 1e-300",
                                                   "at most 10000"]),
    ("example2-square.toml", "reference.wn=1e9", ["--set reference.wn=1e9", "reference.wn = 1000000000.0",
                                                  "at most 10000"]),
    ("example2-square.toml", "reference.max_substep=1e-300", ["reference.max_substep = 1e-300", "at most 10000"]),
])
def test_a_substep_that_would_never_return_is_refused_before_the_run(tmp_path, built_fmus, capsys, scenario,
                                                                     setting, words):
    """``--set plant.max_substep=1e-300``, ``reference.wn=1e9`` or ``reference.max_substep=1e-300``
    never returned: at most 10,000 RK4 substeps a step, checked before the run starts,
    one line naming the option, the value and the bound, exit 2, no run folder."""
    code = main(["run", str(SCENARIOS / scenario), "--set", setting, "--stop", "0.1", "--out", str(tmp_path / "r"),
                 "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and all(w in err for w in words) and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "r" / "summary.json").exists()


def test_the_fmu_still_refuses_a_substep_that_would_never_return_at_its_first_step():
    """The plant alone (another host, no pre-run check) ends its first step in one line."""
    from pptc.plant import example_description, make_plant, plant_settings

    desc = example_description("example2")
    plant = make_plant(desc, {**plant_settings(desc), "max_substep": 1e-300})
    with pytest.raises(ValueError, match="at most 10000"):
        plant.step(0.0, 1e-3)


def test_the_batch_engine_refuses_a_point_with_a_substep_that_would_never_return(tmp_path, built_fmus):
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.config.scenario import load_scenario
    from pptc.studies.batch_points import batch_setup
    from pptc.studies.batch_run import batch_rows
    from pptc.studies.points import PointSpec

    path = SCENARIOS / "example2.toml"
    scenario = load_scenario(path, BUILTIN_NAMES)
    specs = [PointSpec(name, "b", {}, {"plant.max_substep": value}, 1e-3, 0.5, "gauss-seidel", 10, False, str(path),
                       str(tmp_path / name)) for name, value in (("bad", 1e-300), ("good", 1e-3))]
    rows = {r["point"]: r for r in batch_rows(batch_setup(scenario), scenario, specs)()}
    assert rows["bad"]["status"] == "error" and "at most 10000" in rows["bad"]["message"]
    assert rows["bad"]["exit_code"] == 2 and rows["good"]["status"] == "ok"


@pytest.fixture(scope="module")
def sound_run(tmp_path_factory, built_fmus):
    out = tmp_path_factory.mktemp("sound") / "run"
    assert main(["run", str(SCENARIOS / "example2.toml"), "--stop", "0.2", "--out", str(out), "--quiet",
                 "--no-figures"]) == 0
    return out


def _ok_summary(run):
    import json

    return json.loads((run / "summary.json").read_text())


DAMAGES = {
    "summary a list": ("summary.json", "[1, 2, 3]"),
    "summary null": ("summary.json", "null"),
    "summary nested deeply": ("summary.json", "[" * 100000 + "]" * 100000),
    "summary status a number": ("summary.json", lambda run: {**_ok_summary(run), "status": 5}),
    "summary t_end a string": ("summary.json", lambda run: {**_ok_summary(run), "t_end": "late"}),
    "summary ratio a list": ("summary.json", lambda run: {**_ok_summary(run), "max_bound_ratio": [1]}),
    "provenance a list": ("provenance.json", "[]"),
    "provenance analysis a number": ("provenance.json", '{"analysis": 5}'),
    "results without time": ("results.csv", "x,y\n1,2\n3,4\n"),
    "results truncated": ("results.csv", lambda run: (run / "results.csv").read_text()[:-7]),
    "results empty": ("results.csv", ""),
}


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_run_folder_is_one_line_naming_the_file(tmp_path, sound_run, capsys, damage):
    """plot, compare and load_run gave tracebacks on damaged run folders, or "cannot read the run:
    list index out of range": one line naming the file, exit 2; load_run raises PptcError."""
    import json
    import shutil

    import pptc

    name, content = DAMAGES[damage]
    run = tmp_path / "run"
    shutil.copytree(sound_run, run)
    content = content(run) if callable(content) else content
    (run / name).write_text(content if isinstance(content, str) else json.dumps(content))
    if name == "results.csv" and damage == "results truncated":
        assert (run / "results.csv").read_text().splitlines()[-1].count(",") < \
            (run / "results.csv").read_text().splitlines()[0].count(",")
    with pytest.raises(pptc.PptcError) as info:
        run_result = pptc.load_run(run)
        if name == "provenance.json":       # read by the figures, not by load_run itself
            from pptc.figures.replot import analysis_of

            analysis_of(run, run_result)
    assert name in str(info.value) and "\n" not in str(info.value)
    for args in (["plot", str(run)], ["compare", str(run), str(sound_run), "--out", str(tmp_path / "c")]):
        capsys.readouterr()
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert name in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def test_a_results_file_with_a_bom_reads_as_without(tmp_path, sound_run):
    import shutil

    import pptc

    run = tmp_path / "run"
    shutil.copytree(sound_run, run)
    (run / "results.csv").write_bytes(b"\xef\xbb\xbf" + (sound_run / "results.csv").read_bytes())
    a, b = pptc.load_run(run), pptc.load_run(sound_run)
    assert a.names == b.names and (a.time == b.time).all()


@pytest.mark.parametrize("change, key", [({"decimation": 0}, "scenario.decimation"),
                                         ({"decimation": -3}, "scenario.decimation"),
                                         ({"fmi": 7}, "scenario.fmi"),
                                         ({"name": "x/../../esc"}, "scenario.name")])
def test_a_scenario_changed_with_replace_is_checked_again(tmp_path, built_fmus, change, key):
    """``dataclasses.replace`` skips the loader's checks: decimation = 0 was a ZeroDivisionError,
    -3 and fmi = 7 ran, and a name with ``..`` wrote its temporary run outside the temp folder;
    pptc.run checks a given Scenario again."""
    import dataclasses

    import pptc
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.config.scenario import load_scenario

    sc = dataclasses.replace(load_scenario(SCENARIOS / "example2.toml", BUILTIN_NAMES), **change)
    with pytest.raises(pptc.errors.InputError) as info:
        pptc.run(sc, stop=0.1)
    assert key in str(info.value)


@pytest.mark.parametrize("address", ["ucx://host:1", "inproc://x", "notaurl"])
def test_a_scheduler_address_dask_cannot_use_is_one_line(tmp_path, built_fmus, capsys, address):
    """``--scheduler ucx://...`` gave a TypeError traceback, ``inproc://x`` was blamed on the study
    file."""
    pytest.importorskip("distributed")
    code = main(["sweep", str(SCENARIOS / "study-robustness-example2.toml"), "--scheduler", address,
                 "--out", str(tmp_path / "s"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and f"--scheduler {address}" in err and len(err.strip().splitlines()) == 1, err


def test_a_resumed_study_takes_no_linked_or_nested_point(tmp_path, built_fmus):
    """A resume took a ``points/<id>`` folder that is a link to another study's point, and a deeply
    nested point summary gave a RecursionError: both points run again, the link's
    target untouched."""
    import json
    import shutil

    study = tmp_path / "s.toml"
    study.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n[run]\nstop = 0.2\n[[sweep]]\n'
                     f'[[sweep.axis]]\nparameter = "plant.iota"\nvalues = [3.0, 3.2]\n')
    out = tmp_path / "study"
    assert main(["sweep", str(study), "--out", str(out), "--quiet", "--no-figures", "--workers", "1"]) == 0
    first, second = sorted((out / "points").iterdir())
    elsewhere = tmp_path / "elsewhere"
    shutil.copytree(first, elsewhere)
    fake = {**json.loads((elsewhere / "summary.json").read_text()), "max_bound_ratio": 123.0}
    (elsewhere / "summary.json").write_text(json.dumps(fake))
    shutil.rmtree(first)
    first.symlink_to(elsewhere)
    (second / "summary.json").write_text("[" * 100000 + "]" * 100000)
    assert main(["sweep", str(study), "--out", str(out), "--quiet", "--no-figures", "--workers", "1"]) == 0
    assert not first.is_symlink() and json.loads((first / "summary.json").read_text())["max_bound_ratio"] < 1
    assert json.loads((elsewhere / "summary.json").read_text())["max_bound_ratio"] == 123.0
    assert json.loads((second / "summary.json").read_text())["status"] == "ok"
