"""Study criteria beyond the funnel, the parameters checked before any point, [run.parameters],
failed studies and their folders, and the Monte-Carlo scatter figure."""

import csv
import json
from pathlib import Path

import pytest

from pptc.fmubuild import VARIANTS
from pptc.cli import main
from pptc.config.criteria import CRITERIA, unmet_criteria
from pptc.config.study import load_study
from pptc.figures.study_figures import correlation
from pptc.results.summary import STREAMED_METRICS

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]


def _table(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _summary(out, row):
    return json.loads((out / "points" / row["point"] / "summary.json").read_text())


def _write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_criteria_are_the_streamed_metrics():
    assert set(CRITERIA) == set(STREAMED_METRICS)


def test_a_criterion_is_judged_on_every_loop_and_only_on_a_complete_run():
    two = {"status": "ok", "loops": {"MTN": {"max_abs_v": 3.0}, "RBF": {"max_abs_v": 12.0}}}
    assert unmet_criteria({"max_abs_v": 10.0}, two) == ["max_abs_v (RBF)"]
    assert unmet_criteria({"max_abs_v": 12.0}, two) == []                     # at the bound: held
    # a run that ended early is not held; the bounds its partial metrics exceed already are named
    early = {"status": "bound_violated", "loops": {"x": {"max_abs_v": 20.0, "max_abs_aleph": None}}}
    assert unmet_criteria({"max_abs_v": 10.0, "max_abs_aleph": 1.0}, early) == ["run bound_violated", "max_abs_v"]
    assert unmet_criteria({"max_abs_v": 10.0}, {"status": "error", "message": "refused"}) == ["run error"]
    # a complete run: a metric not measured fails, but a finite v without a dominant frequency holds
    calm = {"status": "ok", "loops": {"x": {"max_abs_v": 1.0, "v_dominant_frequency_hz": None,
                                            "rms_e1_last_10s": None}}}
    assert unmet_criteria({"v_dominant_frequency_hz": 2.0}, calm) == []
    assert unmet_criteria({"rms_e1_last_10s": 2.0}, calm) == ["rms_e1_last_10s"]


@pytest.mark.parametrize("table, key, words", [
    ("max_abs_vv = 3.0\n", "criteria.max_abs_vv", "did you mean 'max_abs_v'"),
    ("max_bound = 0.5\n", "criteria.max_bound", "did you mean 'max_bound_ratio'"),
    ("max_abs_v = 0.0\n", "criteria.max_abs_v", "positive"),
    ("max_abs_v = -2\n", "criteria.max_abs_v", "positive"),
    ("max_abs_v = nan\n", "criteria.max_abs_v", "finite"),
    ('max_abs_v = "10 V"\n', "criteria.max_abs_v", "finite number"),
])
def test_bad_criteria_are_one_line_errors(tmp_path, capsys, table, key, words):
    study = _write(tmp_path, f'scenario = "{SCENARIOS / "example2.toml"}"\n[criteria]\n{table}')
    assert main(["sweep", str(study), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and str(study) in err
    assert key in err and words in err, err
    assert not (tmp_path / "o").exists()


CRITERIA_STUDY = """
name = "criteria"
scenario = "{scenario}"
[run]
stop = 1.0
decimation = 10
[run.parameters]
controller.k1 = 45.0
[criteria]
max_abs_v = {bound}
[[sweep]]
name = "k2"
[[sweep.axis]]
parameter = "controller.k2"
values = [5.0, 10.0, 20.0]
[[sweep]]
name = "refused"
[[sweep.axis]]
parameter = "plant.iota"
values = [0.05]                 # below Lambda: the point fails, and so do the criteria
relative = true
"""


def test_criteria_held_follows_each_points_own_summary_and_rerun_rejudges_without_running(tmp_path, built_fmus,
                                                                                          capsys):
    out = tmp_path / "out"
    study = _write(tmp_path, CRITERIA_STUDY.format(scenario=SCENARIOS / "example1.toml", bound=1e9))
    assert main(["sweep", str(study), "--out", str(out), "--workers", "2", "--no-figures"]) == 0
    rows = _table(out / "points.csv")
    assert list(rows[0])[-3:] == ["funnel_held", "criteria_held", "criteria_failed"]
    ok = [r for r in rows if r["status"] == "ok"]
    assert len(ok) == 3 and all(r["criteria_held"] == "True" and r["criteria_failed"] == "" for r in ok)
    (bad,) = [r for r in rows if r["status"] != "ok"]
    assert bad["criteria_held"] == "False" and bad["criteria_failed"] == "run error"
    v = sorted(max(loop["max_abs_v"] for loop in _summary(out, r)["loops"].values()) for r in ok)
    assert v[0] < v[-1]
    # a bound between the points' own max |v|: the table is judged again, no point is run again
    stamps = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/summary.json")}
    bound = (v[0] + v[-1]) / 2
    study.write_text(CRITERIA_STUDY.format(scenario=SCENARIOS / "example1.toml", bound=bound))
    assert main(["sweep", str(study), "--out", str(out), "--no-figures"]) == 0
    assert {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/summary.json")} == stamps
    printed = capsys.readouterr().out
    rows = [r for r in _table(out / "points.csv") if r["status"] == "ok"]
    for r in rows:
        measured = max(loop["max_abs_v"] for loop in _summary(out, r)["loops"].values())
        assert (r["criteria_held"] == "True") == (measured <= bound), (r, measured, bound)
        assert r["criteria_failed"] == ("" if measured <= bound else "max_abs_v")
    assert {r["criteria_held"] for r in rows} == {"True", "False"}
    held = sum(r["criteria_held"] == "True" for r in rows)
    assert f"criteria held in {held}" in printed


def test_run_parameters_apply_to_every_point_as_set_does(tmp_path, built_fmus):
    """A point of a study with [run.parameters] gives the same metrics as ``pptc run --set``, and a
    relative axis takes its nominal value from [run.parameters]."""
    study = _write(tmp_path, f"""
scenario = "{SCENARIOS / 'example1.toml'}"
[run]
stop = 0.5
decimation = 10
[run.parameters]
controller.k1 = 45.0
plant.iota = 3.0
[[sweep]]
[[sweep.axis]]
parameter = "plant.iota"
values = [1.0]
relative = true
""")
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--quiet", "--no-figures", "--workers", "1"]) == 0
    (row,) = _table(out / "points.csv")
    assert float(row["set plant.iota"]) == 3.0                 # 1.0 x the [run.parameters] value
    run = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "example1.toml"), "--stop", "0.5", "--decimation", "10", "--set",
                 "controller.k1=45", "--set", "plant.iota=3.0", "--out", str(run), "--quiet", "--no-figures"]) == 0
    direct = json.loads((run / "summary.json").read_text())
    assert float(row["max_bound_ratio"]) == direct["max_bound_ratio"]
    assert float(row["max_abs_v"]) == direct["max_abs_v"]
    nominal = tmp_path / "nominal"                              # without k1 = 45: another loop
    assert main(["run", str(SCENARIOS / "example1.toml"), "--stop", "0.5", "--decimation", "10", "--set",
                 "plant.iota=3.0", "--out", str(nominal), "--quiet", "--no-figures"]) == 0
    assert json.loads((nominal / "summary.json").read_text())["max_abs_v"] != direct["max_abs_v"]


@pytest.mark.parametrize("text, key, words", [
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plant.lambda"\nvalues = [0.5, 1.0]\nrelative = true\n',
     "sweep[0].axis[0].parameter", ["has no parameter 'lambda'", "did you mean 'Lambda'?"]),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = ["plant.hbar", "plant.iotta"]\nvalues = [1.0]\n',
     "sweep[0].axis[0].parameter[1]", ["has no parameter 'iotta'", "did you mean 'iota'?"]),
    ('[[montecarlo]]\nsamples = 3\n[[montecarlo.axis]]\nparameter = "controller.K1"\nlow = 40\nhigh = 50\n',
     "montecarlo[0].axis[0].parameter", ["did you mean 'k1'?"]),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "plnt.iota"\nvalues = [1.0]\n',
     "sweep[0].axis[0].parameter", ["unknown instance 'plnt'", "did you mean 'plant'?"]),
    ('[[sweep]]\n[[sweep.axis]]\nparameter = "controller.e1"\nvalues = [1.0]\n',
     "sweep[0].axis[0].parameter", ["no parameter (causality output)"]),
    ('[run.parameters]\nplant.lamda = 0.3\n[[sweep]]\n[[sweep.axis]]\nparameter = "step"\nvalues = [1e-3]\n',
     "run.parameters.plant.lamda", ["did you mean 'Lambda'?"]),
])
@pytest.mark.parametrize("scan", [False, True], ids=["sweep", "find-max-step"])
def test_a_study_parameter_unknown_to_its_fmu_stops_it_before_any_point(tmp_path, built_fmus, capsys, text, key,
                                                                       words, scan):
    study = _write(tmp_path, f'scenario = "{SCENARIOS / "example1.toml"}"\n[run]\nstop = 0.5\n' + text)
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out)] + (["--find-max-step"] if scan else [])) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"pptc sweep: error: {study}: {key}: "), err
    for w in words:
        assert w in err, (w, err)
    assert not out.exists()                                     # no study folder, no point folder


def test_a_study_whose_points_all_fail_exits_4_after_writing_its_table(tmp_path, built_fmus, capsys):
    text = (f'scenario = "{SCENARIOS / "example2.toml"}"\n[run]\nstop = 0.5\n[[sweep]]\n[[sweep.axis]]\n'
            f'parameter = "plant.iota"\nvalues = [{{values}}]\nrelative = true\n')
    study = _write(tmp_path, text.format(values="0.04, 0.05"))
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--no-figures", "--workers", "2"]) == 4
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and f"{study}: all 2 points failed" in captured.err
    assert "iota must be > Lambda" in captured.err
    rows = _table(out / "points.csv")
    assert [r["status"] for r in rows] == ["error", "error"]
    written = captured.out.splitlines()[-1]
    assert written.startswith(f"written to {out}/: points.csv") and "figures" not in written
    assert "png" not in written and not list(out.glob("*.png"))
    # the failed points' folders do not pile up: a changed study clears those no longer its points
    first = {p.name for p in (out / "points").iterdir()}
    study.write_text(text.format(values="0.03, 1.0"))
    assert main(["sweep", str(study), "--out", str(out), "--quiet"]) == 0      # one point ok: exit 0
    now = {r["point"]: r["status"] for r in _table(out / "points.csv")}
    assert sorted(now.values()) == ["error", "ok"]
    assert {p.name for p in (out / "points").iterdir()} == set(now) and not first & set(now)
    assert {p.name for p in out.glob("*.png")} == {"funnel_sweep1.png", "max_bound_ratio_distribution.png"}


def test_a_kept_point_with_a_result_is_not_cleared(tmp_path, built_fmus):
    """Only failed points leave with a changed study: a point with a result stays, for reuse."""
    text = (f'scenario = "{SCENARIOS / "example2.toml"}"\n[run]\nstop = 0.3\n[[sweep]]\n[[sweep.axis]]\n'
            f'parameter = "plant.iota"\nvalues = [{{values}}]\nrelative = true\n')
    study = _write(tmp_path, text.format(values="0.05, 1.0"))
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--quiet", "--no-figures", "--workers", "1"]) == 0
    kept = {r["point"] for r in _table(out / "points.csv") if r["status"] == "ok"}
    study.write_text(text.format(values="1.1"))
    assert main(["sweep", str(study), "--out", str(out), "--quiet", "--no-figures", "--workers", "1"]) == 0
    (new,) = _table(out / "points.csv")
    assert {p.name for p in (out / "points").iterdir()} == kept | {new["point"]}


def test_correlation():
    assert correlation([1, 2, 3, 4], [2.0, 4.1, 5.9, 8.0]) == pytest.approx(0.999, abs=1e-3)
    assert correlation([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert correlation([1, 2, float("nan"), 4], [1, 2, 5, 3]) == pytest.approx(correlation([1, 2, 4], [1, 2, 3]))
    assert correlation([1, 2], [1, 2]) is None and correlation([1, 1, 1], [1, 2, 3]) is None


def test_a_monte_carlo_block_gets_a_scatter_figure_of_every_metric(tmp_path, built_fmus, capsys):
    study = _write(tmp_path, f"""
name = "mc"
scenario = "{SCENARIOS / 'example2.toml'}"
[run]
stop = 0.5
decimation = 10
[criteria]
max_abs_v = 50.0
[[montecarlo]]
name = "hyst"
samples = 4
seed = 2
[[montecarlo.axis]]
parameter = "plant.iota"
low = 0.7
high = 1.3
relative = true
[[montecarlo.axis]]
parameter = "plant.hbar"
low = 0.7
high = 1.3
relative = true
""")
    out = tmp_path / "out"
    assert main(["sweep", str(study), "--out", str(out), "--workers", "2"]) == 0
    written = capsys.readouterr().out.splitlines()[-1]
    assert "scatter_hyst.png" in written and "funnel_hyst.png" in written
    assert (out / "scatter_hyst.png").stat().st_size > 20000


def test_the_shipped_criteria_study_runs_and_judges_its_points(tmp_path, built_fmus):
    """scenarios/study-criteria-example1.toml as shipped, on a 1 s horizon with 3 draws."""
    import tomllib

    shipped = SCENARIOS / "study-criteria-example1.toml"
    study = load_study(shipped, BUILTIN)
    assert set(study.criteria) == {"max_abs_v", "max_abs_aleph"} and study.max_step["ratio"] == 1.25
    data = tomllib.loads(shipped.read_text())
    lines = [f'scenario = "{SCENARIOS / data["scenario"]}"', "[run]", "stop = 1.0", "decimation = 10", "[criteria]"]
    lines += [f"{k} = {v}" for k, v in data["criteria"].items()]
    block = data["montecarlo"][0]
    lines += ["[[montecarlo]]", f'name = "{block["name"]}"', "samples = 3", f"seed = {block['seed']}"]
    for axis in block["axis"]:
        lines += ["[[montecarlo.axis]]", f'parameter = "{axis["parameter"]}"', f"low = {axis['low']}",
                  f"high = {axis['high']}", "relative = true"]
    short = _write(tmp_path, "\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["sweep", str(short), "--out", str(out), "--quiet", "--workers", "2"]) == 0
    rows = _table(out / "points.csv")
    assert len(rows) == 3
    for r in rows:
        loops = _summary(out, r)["loops"].values()
        meets = r["status"] == "ok" and all(m[k] <= b for m in loops for k, b in study.criteria.items())
        assert (r["criteria_held"] == "True") == meets, r
    assert (out / "scatter_hysteresis.png").is_file()
