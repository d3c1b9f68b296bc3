"""pptc run end to end: the FMU co-simulation against the in-process oracles, outputs, exit codes."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pptc.fmubuild import VARIANTS
from pptc.cli import main
from pptc.runner.execute import run_scenario
from pptc.config.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]


def _run(tmp_path, name, order=None, quiet=True, figures=False, **overrides):
    sc = load_scenario(SCENARIOS / f"{name}.toml", BUILTIN).with_overrides(order=order, **overrides)
    out = tmp_path / f"{name}-{order}-{overrides.get('step')}-{overrides.get('stop')}"
    out.mkdir()
    return run_scenario(sc, out, quiet=quiet, figures=figures)


def _columns(out_dir):
    with open(out_dir / "results.csv") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(header)}


EXAMPLES = [pytest.param(n, marks=pytest.mark.xdist_group(n)) for n in ("example1", "example2")]


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_cosimulation_equals_in_process_loop_and_keeps_the_funnel(tmp_path, built_fmus, name, sampled_run):
    outcome = run_scenario(load_scenario(SCENARIOS / f"{name}.toml", BUILTIN), tmp_path, quiet=True, figures=False)
    s = outcome.summary
    assert outcome.status == "ok" and outcome.exit_code == 0
    assert s["steps"] == 50000 and s["t_end"] == 50.0 and s["max_bound_ratio"] < 1.0
    cols = _columns(tmp_path)
    ref = sampled_run(name, 1e-3)
    assert np.array_equal(cols["time"], ref.time)
    assert np.max(np.abs(cols["controller.e1"] - ref.e1)) <= 1e-9
    assert np.max(np.abs(cols["controller.v"] - ref.v)) <= 1e-9
    assert np.max(np.abs(cols["plant.aleph"] - ref.aleph)) <= 1e-9
    # summary metrics are those of the rows
    assert s["max_abs_v"] == pytest.approx(np.max(np.abs(cols["controller.v"])), rel=1e-12)
    assert s["max_bound_ratio"] == pytest.approx(np.max(cols["controller.bound_ratio"]), rel=1e-12)
    last = cols["time"] >= 40.0 + 1e-9
    assert s["rms_e1_last_10s"] == pytest.approx(np.sqrt(np.mean(cols["controller.e1"][last] ** 2)), rel=1e-9)
    expected_hz = {"example1": (1.5, 2.5), "example2": (4.0, 4.5)}[name]
    assert expected_hz[0] <= s["v_dominant_frequency_hz"] <= expected_hz[1]
    tv = np.sum(np.abs(np.diff(cols["controller.v"]))) / 50.0
    assert s["v_total_variation_per_s"] == pytest.approx(tv, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_halving_the_step_approaches_the_continuous_reference(name, continuous_run, scenario_run):
    ref = continuous_run(name)
    errs = []
    for h in (2e-3, 1e-3, 5e-4):
        cols = _columns(scenario_run(name, step=h, stop=10.0))
        t = cols["time"]
        idx = np.rint(t / 1e-3).astype(int)             # reference every 1 ms
        keep = np.abs(idx * 1e-3 - t) < 1e-9
        errs.append(np.max(np.abs(cols["controller.e1"][keep] - ref.e1[idx[keep]])))
    assert 1.6 < errs[0] / errs[1] < 2.5 and 1.6 < errs[1] / errs[2] < 2.5, errs


@pytest.mark.slow
@pytest.mark.xdist_group("example1")
def test_jacobi_differs_from_gauss_seidel_by_order_h(scenario_run):
    diffs = []
    for h in (1e-3, 5e-4):
        gs = _columns(scenario_run("example1", "gauss-seidel", step=h, stop=10.0))
        ja = _columns(scenario_run("example1", "jacobi", step=h, stop=10.0))
        diffs.append(np.max(np.abs(gs["controller.e1"] - ja["controller.e1"])))
    assert diffs[0] > 1e-6
    assert 1.6 < diffs[0] / diffs[1] < 2.5, diffs


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_jacobi_keeps_the_funnel(tmp_path, built_fmus, name):
    outcome = _run(tmp_path, name, "jacobi")
    assert outcome.status == "ok" and outcome.summary["max_bound_ratio"] < 1.0


@pytest.mark.xdist_group("example1")
def test_both_orders_report_a_bound_violation_alike(tmp_path, built_fmus):
    """Under Jacobi the violating sample is evaluated in the controller's doStep, after the row of
    t_k was read; the master reads the outputs once more after the discarded step, so the status,
    the violation time and max_bound_ratio (which includes the violating sample) mean the same in
    both orders."""
    got = {}
    for order in ("gauss-seidel", "jacobi"):
        out = tmp_path / order
        code = main(["run", str(SCENARIOS / "example1.toml"), "--set", "plant.x1_0=0.05", "--order", order,
                     "--stop", "1", "--out", str(out), "--no-figures", "--quiet"])
        got[order] = (code, json.loads((out / "summary.json").read_text()))
    for order, (code, s) in got.items():
        assert code == 3 and s["status"] == "bound_violated", (order, s["status"], s["message"])
        assert s["violation_time"] is not None and s["violation_time"] == s["t_end"], order
        assert s["max_bound_ratio"] >= 1.0, order        # the violating sample, not the last row's ratio
        assert s["failed_instance"] == "controller", order
    gs, ja = got["gauss-seidel"][1], got["jacobi"][1]
    assert abs(gs["violation_time"] - ja["violation_time"]) <= 0.01     # the orders differ by O(h)


@pytest.mark.xdist_group("example2")
def test_example2_coarse_step_is_a_bound_violation(tmp_path, built_fmus, capsys):
    out = tmp_path / "coarse"
    code = main(["run", str(SCENARIOS / "example2.toml"), "--step", "0.01", "--stop", "100", "--out", str(out),
                 "--no-figures"])
    assert code == 3
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "bound_violated"
    assert 25.0 < s["violation_time"] < 100.0
    assert s["failed_instance"] == "controller" and "bound violated" in s["message"]
    assert s["max_bound_ratio"] >= 0.999
    cols = _columns(out)
    assert cols["time"][-1] == pytest.approx(s["violation_time"])       # rows up to the violation kept
    assert len(cols["time"]) == round(s["violation_time"] / 0.01) + 1
    assert cols["controller.status"][-1] == 1 and np.all(cols["controller.status"][:-1] == 0)
    assert "bound_violated" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.xdist_group("example1")
def test_example3_compares_mtn_and_rbf(tmp_path, built_fmus):
    outcome = run_scenario(load_scenario(SCENARIOS / "example3.toml", BUILTIN), tmp_path, quiet=True)
    s = outcome.summary
    assert outcome.status == "ok"
    mtn, rbf = s["loops"]["MTN"], s["loops"]["RBF"]
    assert mtn["max_bound_ratio"] < 1 and rbf["max_bound_ratio"] < 1
    assert mtn["rms_e1_last_10s"] == pytest.approx(5.6e-3, abs=0.15e-3)
    assert rbf["rms_e1_last_10s"] == pytest.approx(5.4e-3, abs=0.15e-3)
    assert "errors_compared.png" in s["figures"]
    assert (tmp_path / "errors_compared.png").stat().st_size > 10000


def test_outputs_of_a_short_run(tmp_path, built_fmus, capsys):
    out = tmp_path / "short"
    assert main(["run", str(SCENARIOS / "example1.toml"), "--stop", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "pptc run example1: ok" in text and "results.csv (2001 rows)" in text
    with open(out / "results.csv") as f:
        header = next(csv.reader(f))
    assert header[0] == "time" and "plant.x1" in header and "controller.v" in header
    s = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "status", "message", "t_end", "steps", "wall_s", "max_bound_ratio", "rms_e1_last_10s",
                "max_abs_v", "max_abs_aleph", "violation_time", "v_total_variation_per_s",
                "v_dominant_frequency_hz"):
        assert key in s, key
    assert s["steps"] == 2000 and s["violation_time"] is None and s["wall_s"] > 0
    for png in ("tracking.png", "error_funnel.png", "states.png", "v_aleph.png", "hysteresis_loop.png",
                "theta_norms.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    assert sorted(s["figures"]) == sorted(p.name for p in out.glob("*.png"))


def test_decimation(tmp_path, built_fmus, sampled_run):
    sc = load_scenario(SCENARIOS / "example2.toml", BUILTIN).with_overrides(stop=1.0)
    from dataclasses import replace
    outcome = run_scenario(replace(sc, decimation=10), tmp_path, quiet=True, figures=False)
    cols = _columns(tmp_path)
    assert len(cols["time"]) == 101 and cols["time"][1] == pytest.approx(0.01)
    ref = sampled_run("example2", 1e-3, 1.0)
    assert np.max(np.abs(cols["controller.e1"] - ref.e1[::10])) <= 1e-9
    assert outcome.summary["max_abs_v"] == pytest.approx(np.max(np.abs(ref.v)), rel=1e-9)  # every step counts


def test_run_folders_are_never_mixed(tmp_path, built_fmus, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = ["run", str(SCENARIOS / "example2.toml"), "--stop", "0.1", "--no-figures", "--quiet"]
    assert main(args) == 0 and main(args) == 0
    assert (tmp_path / "runs" / "example2" / "summary.json").is_file()
    assert (tmp_path / "runs" / "example2-2" / "summary.json").is_file()
    assert main(args + ["--out", "runs/example2"]) == 2
    assert "already holds a run; use --force" in capsys.readouterr().err
    assert main(args + ["--out", "runs/example2", "--force"]) == 0


@pytest.mark.parametrize("extra, words", [
    (["--step", "-1"], ["--step", "must be > 0"]),
    (["--stop", "0"], ["--stop", "greater than"]),
    (["--step", "100"], ["--step", "longer than the horizon"]),
])
def test_bad_overrides_are_one_line_errors(tmp_path, capsys, extra, words):
    assert main(["run", str(SCENARIOS / "example1.toml"), "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    for w in words:
        assert w in err


def test_missing_scenario_file(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "nope.toml: no such file" in capsys.readouterr().err


def test_readme_scenario_example_is_valid(tmp_path):
    """The scenario shown in the README parses and validates (with a built-in FMU for the path)."""
    text = (SCENARIOS.parent / "README.md").read_text()
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    block = block.replace('"../my_fmus/Controller.fmu"', '"PptcControllerN2"')
    path = tmp_path / "readme.toml"
    path.write_text(block)
    sc = load_scenario(path, BUILTIN)
    assert sc.name == "my-study" and sc.decimation == 10 and len(sc.connections) == 3


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("example*.toml")), ids=lambda p: p.name)
def test_shipped_scenarios_are_valid(path):
    sc = load_scenario(path, BUILTIN)
    assert sc.stop == 50.0 and sc.step == 1e-3 and sc.analysis


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("study-*.toml")), ids=lambda p: p.name)
def test_shipped_studies_are_valid(path):
    from pptc.config.study import load_study

    study = load_study(path, BUILTIN)
    if path.name == "study-arm-max-step.toml":      # a step scan only (--find-max-step), over 20 s
        assert not study.blocks and study.stop == 20.0 and study.criteria
        return
    if path.name == "study-montecarlo-example2.toml":   # the batch engine's 10,000 draws over 10 s
        assert study.engine == "batch" and study.stop == 10.0 and study.blocks[0].samples == 10_000
        return
    assert study.blocks and study.stop == 50.0
    expected = {"study-example4-gains.toml": 27}.get(path.name, 20)   # points as the file's axes give them
    assert len(study.points(lambda p: 1.0)) == expected
