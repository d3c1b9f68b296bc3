"""Hostile corpus, figures side: a figure never loses a result.

The results (max_step.json, points.csv) are written before any figure; a figure draws whatever the
data (huge as 1.8e289, infinite, NaN, constant, empty), saying on it what it could not draw as it
is; a figure that fails anyway is one line and the command's result stands. The numpy warnings the
tool expects on diverged points (overflow in dot, invalid value in divide) do not reach the terminal.
"""

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from pptc.cli import main
from pptc.config.study import load_study
from pptc.figures import layout, scan_figure, study_figures
from pptc.fmubuild import VARIANTS
from pptc.studies import max_step

pytestmark = pytest.mark.faults

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]


class Diverging:
    """Holds up to 0.01 s; beyond, the failing steps command |v| up to 1.8e289 (then inf), their ratio
    and aleph huge, infinite or NaN, as a plant that diverges does."""

    def __init__(self, v=1.8e289, held=0.01):
        self.v, self.held = v, held

    def __call__(self, steps):
        rows = []
        for k, h in enumerate(steps):
            ok = h < self.held
            big = [self.v, math.inf, self.v / 3, math.nan][k % 4]
            rows.append({"step": h, "status": "ok" if ok else "error", "funnel_held": ok,
                         "max_bound_ratio": 0.3 if ok else [1e289, math.inf, math.nan, 5.0][k % 4],
                         "max_abs_v": 4.0 + h if ok else big, "max_abs_aleph": 2.0 if ok else -big})
        return rows


def _own(captured):
    """(stdout, stderr) without the FMU builds' warnings (a win64 binary shipped unpatched), which
    the session's first build of the FMUs may print."""
    out, err = captured
    return out, "".join(line for line in err.splitlines(keepends=True) if not line.startswith("warning: "))


def _study(tmp_path, criteria=""):
    path = tmp_path / "s.toml"
    path.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n{criteria}'
                    "[find_max_step]\nlow = 1e-3\nhigh = 5e-2\nratio = 1.5\nresolution = 0.05\n")
    return load_study(path, BUILTIN)


@pytest.mark.parametrize("v", [1.8e289, 1.7e308, 1e101, 5.0], ids=["1.8e289", "max-double", "past-ceiling", "small"])
@pytest.mark.parametrize("criteria", ["", "[criteria]\nmax_abs_v = 1e300\n", "[criteria]\nmax_abs_aleph = 3.0\n"],
                         ids=["no-criteria", "huge-bound", "aleph-bound"])
def test_the_scan_figure_draws_huge_infinite_and_nan_steps(tmp_path, capfd, v, criteria):
    out = tmp_path / "out"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = max_step.find_max_step(_study(tmp_path, criteria), out, quiet=True, evaluate=Diverging(v))
    assert not [w for w in caught if "numpy" in str(w.filename) or "matplotlib" in str(w.filename)], caught
    written = json.loads((out / "max_step.json").read_text())
    assert written["safe_step"] == result["safe_step"] and result["safe_step"] < 0.01
    assert "max_step.png" in written["written"] and (out / "max_step.png").stat().st_size > 10000
    err = capfd.readouterr().err
    assert "Warning" not in err and "Traceback" not in err and "was not drawn" not in err, err


def test_a_scan_figure_that_fails_anyway_is_one_line_and_the_result_stands(tmp_path, capfd, monkeypatch):
    def broken(path, result):
        raise OverflowError("cannot convert float infinity to integer")
    monkeypatch.setattr(scan_figure, "_draw", broken)
    out = tmp_path / "out"
    result = max_step.find_max_step(_study(tmp_path), out, quiet=True, evaluate=Diverging())
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "max_step.png was not drawn (OverflowError" in err[0] and "results stand" in err[0]
    written = json.loads((out / "max_step.json").read_text())
    assert written["safe_step"] == result["safe_step"] is not None and "max_step.png" not in written["written"]
    assert not (out / "max_step.png").exists()


def test_pptc_sweep_find_max_step_prints_the_safe_step_when_the_figure_fails(tmp_path, capfd, monkeypatch):
    """The command: exit 0, the safe step printed, max_step.json written; the figure's failure one line."""
    def broken(path, result):
        raise OverflowError("cannot convert float infinity to integer")
    monkeypatch.setattr(scan_figure, "_draw", broken)
    monkeypatch.setattr(max_step._StepPoints, "run", lambda self, steps: self.injected(Diverging())(steps))
    path = tmp_path / "s.toml"
    path.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n'
                    "[find_max_step]\nlow = 1e-3\nhigh = 5e-2\nratio = 1.5\nresolution = 0.05\n")
    capfd.readouterr()
    code = main(["sweep", str(path), "--find-max-step", "--out", str(tmp_path / "out")])
    out, err = _own(capfd.readouterr())
    assert code == 0, err
    assert "safe step" in out and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert json.loads((tmp_path / "out" / "max_step.json").read_text())["safe_step"] is not None


def test_pptc_sweep_find_max_step_on_diverging_steps_draws_the_figure(tmp_path, capfd, monkeypatch):
    monkeypatch.setattr(max_step._StepPoints, "run", lambda self, steps: self.injected(Diverging())(steps))
    path = tmp_path / "s.toml"
    path.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n'
                    "[find_max_step]\nlow = 1e-3\nhigh = 5e-2\nratio = 1.5\nresolution = 0.05\n")
    capfd.readouterr()
    code = main(["sweep", str(path), "--find-max-step", "--out", str(tmp_path / "out")])
    out, err = _own(capfd.readouterr())
    assert code == 0 and err.strip() == "", err
    assert "max_step.png" in out and (tmp_path / "out" / "max_step.png").is_file()


# -- a study's figures ------------------------------------------------------------------------------
MC_STUDY = """scenario = "{scenario}"
[criteria]
max_abs_v = 1e3
[[montecarlo]]
name = "mc"
samples = 12
[[montecarlo.axis]]
parameter = "plant.iota"
low = 2.0
high = 4.0
[[sweep]]
name = "grid"
[[sweep.axis]]
parameter = "plant.iota"
values = [2.0, 3.0, 4.0]
[[sweep]]
name = "map"
[[sweep.axis]]
parameter = "plant.iota"
values = [2.0, 3.0]
[[sweep.axis]]
parameter = "plant.hbar"
values = [1.0, 2.0]
"""

DATA = {
    "diverged": lambda k: [1.8e289, math.inf, math.nan, 3.0, -1e300, 1e-300][k % 6],
    "constant": lambda k: 7.0,
    "all-nan": lambda k: math.nan,
    "all-huge": lambda k: 1.7e308,
    "mixed-sign": lambda k: (-1) ** k * 10.0 ** min(k * 20, 300),
}


def _rows(study, make):
    rows = []
    for point in study.points(lambda p: 3.0):
        k = len(rows)
        value = make(k)
        row = {"block": point.block, "status": "error" if k % 5 == 4 else "ok", "funnel_held": k % 3 != 0,
               "criteria_held": k % 2 == 0, **point.coordinates}
        for metric in study_figures.SCATTER_METRICS:
            row[metric] = value
        rows.append(row)
    return rows


@pytest.mark.parametrize("data", sorted(DATA))
def test_study_figures_draw_any_data_without_a_warning(tmp_path, capfd, data):
    path = tmp_path / "st.toml"
    path.write_text(MC_STUDY.format(scenario=SCENARIOS / "example2.toml"))
    study = load_study(path, BUILTIN)
    rows = _rows(study, DATA[data])
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a warning that escapes fails the test
        written = study_figures.write_sweep_figures(tmp_path, study, rows)
    names = {p.name for p in written}
    assert {"funnel_grid.png", "funnel_map.png"} <= names
    if data != "all-nan":
        assert {"scatter_mc.png", "max_bound_ratio_distribution.png"} <= names
    err = capfd.readouterr().err
    assert err == "", err


def test_a_study_figure_that_fails_is_one_line_and_the_others_are_drawn(tmp_path, capfd, monkeypatch):
    path = tmp_path / "st.toml"
    path.write_text(MC_STUDY.format(scenario=SCENARIOS / "example2.toml"))
    study = load_study(path, BUILTIN)

    def broken(*args):
        raise ValueError("Image size of 100000x3 pixels is too large")
    monkeypatch.setattr(study_figures, "write_scatter_figure", broken)
    written = study_figures.write_sweep_figures(tmp_path, study, _rows(study, DATA["diverged"]))
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scatter_mc.png was not drawn (ValueError" in err[0]
    assert {p.name for p in written} == {"funnel_mc.png", "funnel_grid.png", "funnel_map.png",
                                         "max_bound_ratio_distribution.png"}


def test_correlations_over_diverged_points_raise_no_warning():
    x = np.linspace(1.0, 2.0, 50)
    y = np.where(np.arange(50) % 7 == 0, 1.8e289, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = study_figures.correlation(x, y)
        assert r is None or -1.0 <= r <= 1.0
        assert study_figures.correlation(x, np.full(50, 1e300)) is None        # constant
        assert study_figures.correlation(x, x * 1e307) is None or study_figures.correlation(x, x * 1e307) > 0.99


def test_the_axis_helpers():
    values, clipped, bad = layout.drawable([1.0, 1.8e289, -1e300, math.inf, math.nan, True, None, 3])
    assert clipped == 2 and bad == 4 and values[1] == layout.CEILING and values[2] == -layout.CEILING
    assert layout.choose_scale([1.0, 1e6]) == "log" and layout.choose_scale([5.0, 5.0]) == "linear"
    assert layout.choose_scale([-1e6, 1.0]) == "symlog" and layout.choose_scale([]) == "linear"
    assert layout.choose_scale([1.0, 2.0]) == "linear" and layout.choose_scale([0.0, 1e9]) == "linear"
    assert "2 values beyond" in layout.limits_note(2, 0) and "not finite" in layout.limits_note(0, 1)
    assert layout.limits_note(0, 0) == ""
