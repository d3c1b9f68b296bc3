"""Hostile corpus, study steps (issue 33, item 4): steps and horizons no run can have are refused by
both engines before any point runs, by the check ``pptc run`` makes (exit 2, one line naming the key
or axis and the value); a point whose run fails reaches the study's line as one line."""

import json
from pathlib import Path

import pytest

from pptc.cli import main
from pptc.config import tomlfile
from pptc.studies import points, worker

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _axis(values: str) -> str:
    return f'[[sweep]]\nname = "h"\n[[sweep.axis]]\nparameter = "step"\nvalues = {values}\n'


CASES = [   # (study text after the scenario line, the key named, the value named)
    (_axis("[0.0]"), "sweep[0].axis[0]", "0.0"),
    (_axis("[1e-3, -1e-3]"), "sweep[0].axis[0]", "-0.001"),
    (_axis("[nan]"), "sweep[0].axis[0].values[0]", "nan"),
    (_axis("[1e-3, 0.5]") + '[run]\nstop = 0.2\n', "sweep[0].axis[0]", "0.5"),      # longer than the horizon
    ('[run]\nstop = 1e6\nstep = 1e-9\n' + _axis("[1e-9]"), "run.step", "1e-09"),
    ('[run]\nstop = 1e9\n' + _axis("[1e-3]"), "run.step", "1000000000.0"),
    ('[run]\nstop = 0.2\n' + _axis("[1e-3, 1e-12]"), "sweep[0].axis[0]", "1e-12"),
    ('[run]\nstop = 10\n' + _axis("[1e-9]"), "sweep[0].axis[0]", "GiB"),            # the RMS window's memory
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "step"\nvalues = [0.0, 2.0]\nrelative = true\n', "sweep[0].axis[0]",
     "0.0"),
    ('[[montecarlo]]\nsamples = 5\n[[montecarlo.axis]]\nparameter = "step"\nlow = -1e-3\nhigh = 1e-3\n',
     "montecarlo[0].axis[0]", "must be > 0"),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = ["step", "plant.hbar"]\nvalues = [0.001, 0.0]\n', "sweep[0].axis[0]",
     "0.0"),
]


@pytest.mark.parametrize("engine", ["batch", "fmu"])
@pytest.mark.parametrize("text, key, value", CASES, ids=[f"steps{i}" for i in range(len(CASES))])
def test_a_step_no_run_can_have_is_refused_before_any_point_runs(built_fmus, tmp_path, capsys, monkeypatch, engine,
                                                                  text, key, value):
    study = tmp_path / "st.toml"
    study.write_text(f'name = "steps"\nscenario = "{SCENARIOS / "example2.toml"}"\n' + text)
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    code = main(["sweep", str(study), "--engine", engine, "--no-figures", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if not line.startswith("warning: ")]
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert key in lines[0] and value in lines[0], lines[0]
    assert not (tmp_path / "out").exists()          # no point ran, nothing was written


@pytest.mark.parametrize("options, value", [(["--step", "1e-9", "--stop", "1e6"], "1e-09"),
                                            (["--stop", "1e9"], "1000000000.0"),
                                            (["--step", "1e-12", "--stop", "0.2"], "1e-12"),
                                            (["--step", "0"], "0.0")])
def test_pptc_run_refuses_the_same_steps(built_fmus, tmp_path, capsys, options, value):
    capsys.readouterr()
    code = main(["run", str(SCENARIOS / "example2.toml"), *options, "--out", str(tmp_path / "run"), "--no-figures"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and value in err and "--step" in err, err
    assert not (tmp_path / "run").exists()


def test_the_limits_are_the_memory_and_the_work_of_a_run():
    assert tomlfile.work_problem(0.0, 50.0, 1e-3) is None
    assert tomlfile.work_problem(0.0, 1.0, 1e-8) is None                   # 1e8 steps, a window of 1e8 + 1
    assert "steps a run" in tomlfile.work_problem(0.0, tomlfile.MAX_STEPS * 1e-3 * 1.01, 1e-3)
    window = tomlfile.work_problem(0.0, 10.0, 10.0 / tomlfile.MAX_WINDOW_VALUES / 1.01)
    assert window is not None and "RMS" in window
    assert tomlfile.work_problem(0.0, 10.0, 10.0 / tomlfile.MAX_WINDOW_VALUES * 1.01) is None


def _fails(_spec, _work):
    raise MemoryError()


def test_a_point_whose_run_raises_answers_one_line(monkeypatch, tmp_path):
    monkeypatch.setattr(worker, "run_point_here", _fails)
    spec = points.PointSpec("p", "b", {}, {}, 1e-12, 0.2, "gauss-seidel", 1, False, "s.toml", str(tmp_path / "p"))
    answer = worker._answer(json.dumps({"spec": json.loads(spec.to_json()), "work": str(tmp_path / "w")}))
    assert answer["returncode"] == 1
    assert "\n" not in answer["stderr"] and "Traceback" not in answer["stderr"]
    assert "MemoryError" in answer["stderr"] and "out of memory" in answer["stderr"]


def test_a_point_process_that_died_with_a_traceback_is_recorded_in_one_line(tmp_path):
    spec = points.PointSpec("p", "b", {}, {}, 1e-3, 0.2, "gauss-seidel", 1, False, "s.toml",
                            str(tmp_path / "points" / "p"))
    said = 'Traceback (most recent call last):\n  File "x.py", line 1, in <module>\nValueError: the reason\n'
    row = points.run_point(spec, lambda _spec, _work: (1, said, False))
    assert row["status"] == "error" and row["message"] == "ValueError: the reason"
