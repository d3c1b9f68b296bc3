"""Reference signals: the package against closed forms, the FMU against the package, the closed loop."""

import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmu_harness import Instance
from pptc.fmubuild import build_reference_table
from pptc.cli import main
from pptc.reference import (Prefilter, Ramp, ReferenceGenerator, Sine, Square, Step, Table, TableError, make_signal,
                       read_table_csv)

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
H = 1e-3
TIMES = [-1.0, 0.0, 0.3, 1.0, 1.7, 2.5, 4.0, 7.9]


# -- signals -------------------------------------------------------------------------------------
def test_sine_closed_form():
    s = Sine(0.7, 2.5, 0.3, -0.1)
    for t in TIMES:
        assert s.value(t) == pytest.approx(0.7 * math.sin(2.5 * t + 0.3) - 0.1, abs=1e-15)
        assert s.derivative(t) == pytest.approx(0.7 * 2.5 * math.cos(2.5 * t + 0.3), abs=1e-15)
        assert s.left(t) == s.value(t)


def test_step_closed_form():
    s = Step(2.0, 1.0, 0.5)
    assert [s.value(t) for t in (0.0, 0.999, 1.0, 3.0)] == [0.5, 0.5, 2.5, 2.5]
    assert [s.left(t) for t in (0.999, 1.0, 1.001)] == [0.5, 0.5, 2.5]
    assert all(s.derivative(t) == 0.0 for t in TIMES)


def test_square_closed_form():
    w, phi = 2.0, 0.4
    s = Square(0.3, w, phi, 0.1)
    for t in np.linspace(0.01, 10.0, 997):
        sign = math.copysign(1.0, math.sin(w * t + phi))
        assert s.value(t) == pytest.approx(0.1 + 0.3 * sign, abs=1e-15), t
        assert s.left(t) == s.value(t)    # away from the edges
    # edges: the value is right-continuous, the left limit the level before the edge
    up, down = Square(1.0, math.pi, 0.0, 0.0), Square(1.0, math.pi, 0.0, 0.0)
    assert (up.value(0.0), up.left(0.0)) == (1.0, -1.0)
    assert (down.value(1.0), down.left(1.0)) == (-1.0, 1.0)
    # phase pi starts exactly on the lower level
    assert Square(0.2, 0.5, math.pi, 0.2).value(0.0) == 0.0
    assert Square(0.2, 0.5, math.pi, 0.2).value(math.pi / 0.5 + 1e-9) == pytest.approx(0.4)


def test_ramp_closed_form():
    r = Ramp(0.5, 2.0, -1.0)
    for t in TIMES:
        assert r.value(t) == pytest.approx(-1.0 + 0.5 * max(0.0, t - 2.0), abs=1e-15)
        assert r.derivative(t) == (0.5 if t >= 2.0 else 0.0)


def test_table_interpolates_and_holds_at_the_ends():
    tab = Table([0.0, 1.0, 3.0, 3.5], [1.0, 3.0, -1.0, -1.0])
    expected = {-5.0: 1.0, 0.0: 1.0, 0.25: 1.5, 1.0: 3.0, 2.0: 1.0, 2.5: 0.0, 3.0: -1.0, 3.2: -1.0, 99.0: -1.0}
    for t, want in expected.items():
        assert tab.value(t) == pytest.approx(want, abs=1e-15), t
    assert [tab.derivative(t) for t in (-1.0, 0.0, 0.5, 1.0, 2.9, 3.0, 3.5, 4.0)] == \
           [0.0, 2.0, 2.0, -2.0, -2.0, 0.0, 0.0, 0.0]
    assert np.allclose([tab.value(t) for t in np.linspace(-1, 5, 301)],
                       np.interp(np.linspace(-1, 5, 301), tab.times, tab.values), atol=1e-15, rtol=0)


@pytest.mark.parametrize("times, values, match", [
    ([0.0], [1.0], "at least 2"),
    ([0.0, 1.0, 1.0], [0, 1, 2], "point 2: time 1.0 is not greater"),
    ([0.0, 2.0, 1.0], [0, 1, 2], "point 2"),
    ([0.0, float("nan")], [0, 1], "point 1"),
    ([0.0, 1.0], [0, float("inf")], "point 1"),
])
def test_table_validation(times, values, match):
    with pytest.raises(ValueError, match=match):
        Table(times, values)


def test_invalid_parameters_are_named():
    with pytest.raises(ValueError, match="sine parameter amplitude"):
        Sine(float("nan"))
    with pytest.raises(ValueError, match="parameter signal must be one of 0 = sine"):
        ReferenceGenerator.from_parameters(7)
    with pytest.raises(ValueError, match="wn"):
        ReferenceGenerator(Step(), wn=-1.0)
    with pytest.raises(ValueError, match="zeta"):
        ReferenceGenerator(Step(), wn=2.0, zeta=-0.5)
    with pytest.raises(ValueError, match="needs a table"):
        make_signal("table")


# -- prefilter -----------------------------------------------------------------------------------
def _step_response(wn, zeta, tau):
    """(y, y') of yf'' + 2 zeta wn yf' + wn^2 yf = wn^2 for a unit step at tau = 0, at rest on 0."""
    if tau < 0:
        return 0.0, 0.0
    if zeta < 1:
        wd = wn * math.sqrt(1 - zeta * zeta)
        e = math.exp(-zeta * wn * tau)
        return (1 - e * (math.cos(wd * tau) + zeta * wn / wd * math.sin(wd * tau)),
                e * wn * wn / wd * math.sin(wd * tau))
    if zeta == 1:
        e = math.exp(-wn * tau)
        return 1 - e * (1 + wn * tau), wn * wn * tau * e
    s = wn * math.sqrt(zeta * zeta - 1)
    p1, p2 = -zeta * wn + s, -zeta * wn - s       # the two real poles
    return (1 + (p2 * math.exp(p1 * tau) - p1 * math.exp(p2 * tau)) / (p1 - p2),
            p1 * p2 * (math.exp(p1 * tau) - math.exp(p2 * tau)) / (p1 - p2))


@pytest.mark.parametrize("wn, zeta, tol", [(5.0, 0.3, 1e-10), (2.0, 1.0, 1e-10), (3.0, 2.0, 1e-10),
                                           (20.0, 0.5, 1e-8), (50.0, 1.0, 1e-7), (250.0, 0.7, 1e-7)])
def test_prefilter_matches_the_analytic_step_response(wn, zeta, tol):
    amplitude, step_time, offset = 0.8, 1.0, -0.2
    gen = ReferenceGenerator(Step(amplitude, step_time, offset), wn=wn, zeta=zeta)
    assert (gen.yr, gen.yr_dot) == (offset, 0.0)        # at rest on r(t0)
    worst_y = worst_d = 0.0
    for k in range(6000):
        gen.advance(k * H, H)
        y, d = _step_response(wn, zeta, gen.time - step_time)
        worst_y = max(worst_y, abs(gen.yr - (offset + amplitude * y)))
        worst_d = max(worst_d, abs(gen.yr_dot - amplitude * d) / wn)
    assert worst_y <= tol * amplitude and worst_d <= tol * amplitude, (worst_y, worst_d)
    assert gen.yr_raw == offset + amplitude


def test_prefilter_substep_bound():
    assert Prefilter(2.0, 1.0).hmax == 1e-3
    assert Prefilter(250.0, 1.0).hmax == pytest.approx(2e-4)
    assert Prefilter(2.0, 1.0, max_substep=1e-4).hmax == 1e-4


def test_without_filter_the_output_is_the_signal():
    gen = ReferenceGenerator(Square(0.2, 0.5, math.pi, 0.2), wn=0.0)
    for k in range(8000):
        assert gen.yr == gen.yr_raw == gen.signal.value(gen.time)
        gen.advance(k * H, H)


def test_state_round_trip_is_exact():
    gen = ReferenceGenerator(Square(0.2, 3.0, 0.0, 0.0), wn=8.0, zeta=0.6)
    for k in range(700):
        gen.advance(k * H, H)
    saved = json.loads(json.dumps(gen.get_state()))
    first = []
    for k in range(700, 1400):
        gen.advance(k * H, H)
        first.append((gen.yr, gen.yr_dot))
    other = ReferenceGenerator(Square(0.2, 3.0, 0.0, 0.0), wn=8.0, zeta=0.6)
    other.set_state(saved)
    second = []
    for k in range(700, 1400):
        other.advance(k * H, H)
        second.append((other.yr, other.yr_dot))
    assert first == second


# -- CSV tables ----------------------------------------------------------------------------------
def test_read_table_csv_with_and_without_header(tmp_path):
    (tmp_path / "a.csv").write_text("time,value\n0,1\n\n2,3\n5.5,-1e-1\n")
    (tmp_path / "b.csv").write_text("0, 1\n2, 3\n5.5, -1e-1\n")
    for name in ("a.csv", "b.csv"):
        tab = read_table_csv(tmp_path / name)
        assert tab.times == (0.0, 2.0, 5.5) and tab.values == (1.0, 3.0, -0.1)


BAD_CSVS = [
    ("missing", None, "no such file"),
    ("text", "t,y\n0,0\n1,abc\n", "row 3, column 2 (value): 'abc' is not a number"),
    ("text_time", "0,0\nx1,1\n", "row 2, column 1 (time): 'x1' is not a number"),
    ("one_row", "time,value\n0,1\n", "needs at least 2 rows"),
    ("empty", "", "needs at least 2 rows"),
    ("equal_time", "0,0\n1,1\n1,2\n", "row 3: time 1.0 is not greater than the previous time 1.0 (row 2)"),
    ("decreasing", "0,0\n2,1\n1,2\n", "row 3: time 1.0 is not greater"),
    ("nan", "0,0\n1,nan\n", "row 2, column 2 (value): 'nan' is not finite"),
    ("inf_time", "0,0\ninf,1\n", "row 2, column 1 (time): 'inf' is not finite"),
    ("three_cells", "0,0\n1,1,1\n", "row 2: expected 2 cells"),
]


@pytest.mark.parametrize("label, text, message", BAD_CSVS, ids=[b[0] for b in BAD_CSVS])
def test_cli_table_errors_are_one_line(tmp_path, capsys, label, text, message):
    path = tmp_path / f"{label}.csv"
    if text is not None:
        path.write_text(text)
    with pytest.raises(TableError, match=message.replace("(", r"\(").replace(")", r"\)")):
        read_table_csv(path)
    assert main(["build", "--reference-table", str(path), "--name", "Profile", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(path) in err and "Traceback" not in err
    assert not (tmp_path / "Profile.fmu").exists()


@pytest.mark.parametrize("argv, message", [
    (["--name", "1abc"], "must be a plain identifier"),
    (["--name", "my-profile"], "must be a plain identifier"),
    (["--name", "PptcReference"], "built-in FMU"),
    ([], "go together"),
    (["--name", "P", "--only", "PptcReference"], "drop --only"),
])
def test_cli_table_name_errors(tmp_path, capsys, argv, message):
    (tmp_path / "t.csv").write_text("0,0\n1,1\n")
    assert main(["build", "--reference-table", str(tmp_path / "t.csv"), "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert main(["build", "--name", "P", "--out", str(tmp_path)]) == 2
    assert "go together" in capsys.readouterr().err


# -- the FMU -------------------------------------------------------------------------------------
SETTINGS = {
    "sine": {"signal": 0, "amplitude": 0.4, "frequency": 2.0, "phase": 0.3, "offset": 0.1},
    "step": {"signal": 1, "amplitude": 0.5, "step_time": 0.25, "offset": -0.1, "wn": 20.0, "zeta": 0.5},
    "square": {"signal": 2, "amplitude": 0.2, "frequency": 5.0, "phase": math.pi, "offset": 0.2, "wn": 12.0},
    "ramp": {"signal": 3, "slope": 2.0, "start_time": 0.1, "offset": 0.3, "wn": 4.0, "zeta": 1.3},
}


def _in_process(settings, times, table=None):
    p = dict(settings)
    gen = ReferenceGenerator.from_parameters(p.pop("signal"), t0=0.0, table=table, **p)
    rows = []
    for k, t in enumerate(times):
        if k:
            gen.advance(times[k - 1], t - times[k - 1])
        rows.append((gen.yr, gen.yr_raw, gen.yr_dot))
    return np.array(rows)


def test_reference_fmu_valid_and_described(built_fmus):
    path = built_fmus["PptcReference"]
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    names = [v.name for v in sorted(md.modelVariables, key=lambda v: v.valueReference)]
    assert names == ["yr", "yr_raw", "yr_dot", "signal", "amplitude", "frequency", "phase", "offset", "step_time",
                     "start_time", "slope", "wn", "zeta", "max_substep", "error_message"]
    assert not [v for v in md.modelVariables if v.causality == "input"]
    assert {u.variable.name: u.dependencies for u in md.outputs} == {"yr": [], "yr_raw": [], "yr_dot": [],
                                                                     "error_message": []}
    units = {v.name: v.unit for v in md.modelVariables if v.type == "Real"}
    assert (units["frequency"], units["wn"], units["step_time"], units["yr_dot"]) == ("rad/s", "rad/s", "s", "1/s")
    assert all(v.description for v in md.modelVariables)
    with zipfile.ZipFile(path) as z:
        variant = json.loads(z.read("resources/pptc_variant.json"))
    assert variant["core"].startswith("pptcfmu_reference_") and "table" not in variant


@pytest.mark.parametrize("name", list(SETTINGS))
def test_reference_fmu_matches_the_package(built_fmus, name):
    res = simulate_fmu(str(built_fmus["PptcReference"]), start_time=0.0, stop_time=1.0, step_size=H,
                       output_interval=H, start_values=SETTINGS[name], output=["yr", "yr_raw", "yr_dot"])
    assert len(res) == 1001
    want = _in_process(SETTINGS[name], list(res["time"]))
    got = np.column_stack([res["yr"], res["yr_raw"], res["yr_dot"]])
    assert np.max(np.abs(got - want)) <= 1e-12
    assert np.ptp(res["yr"]) > 0.05       # really moving


def test_reference_fmu_refuses_bad_parameters(built_fmus):
    for start, word in (({"signal": 4}, "needs a table"), ({"signal": 9}, "signal must be one of"),
                        ({"wn": -1.0}, "wn"), ({"zeta": -1.0, "wn": 1.0}, "zeta")):
        inst = Instance(built_fmus["PptcReference"], "bad", initialize=False)
        try:
            with pytest.raises(Exception):
                inst.initialize(start)
            messages = [r.message for r in inst.log.errors()]
            assert inst.errored and any(word in m for m in messages), (start, messages)
            assert word in inst.error_message(), start
        finally:
            inst.close()


def test_reference_fmu_state_round_trip_is_bit_exact(built_fmus):
    path = built_fmus["PptcReference"]
    outs = ["yr", "yr_raw", "yr_dot"]

    def run(inst, k0, steps):
        rows = []
        for k in range(k0, k0 + steps):
            inst.fmu.doStep(k * H, H)
            rows.append(tuple(inst.get(outs)))
        return rows

    with Instance(path, "a", SETTINGS["square"]) as a:
        run(a, 0, 700)
        state = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(state)
        first = run(a, 700, 700)
        a.fmu.setFMUstate(state)
        assert run(a, 700, 700) == first
        a.fmu.freeFMUstate(state)
    with Instance(path, "b") as b:                      # a fresh instance, default parameters
        state = b.fmu.deSerializeFMUstate(blob)
        b.fmu.setFMUstate(state)
        assert run(b, 700, 700) == first
        b.fmu.freeFMUstate(state)
    assert len({r[1] for r in first}) == 2           # the wave jumped inside the window


def test_table_fmu(tmp_path):
    csv_path = tmp_path / "profile.csv"
    csv_path.write_text("time,value\n0.1,0\n0.4,0.3\n0.6,-0.2\n")
    path, rebuilt = build_reference_table(csv_path, "MyProfile", tmp_path)
    assert rebuilt and path == tmp_path / "MyProfile.fmu"
    assert build_reference_table(csv_path, "MyProfile", tmp_path) == (path, False)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == "MyProfile"
    assert {v.name: v.start for v in md.modelVariables}["signal"] == "4"
    table = read_table_csv(csv_path)
    for settings in ({"signal": 4}, {"signal": 4, "wn": 30.0, "zeta": 0.8}):
        res = simulate_fmu(str(path), stop_time=1.0, step_size=H, output_interval=H, start_values=settings,
                           output=["yr", "yr_raw", "yr_dot"])
        want = _in_process(settings, list(res["time"]), table)
        assert np.max(np.abs(np.column_stack([res["yr"], res["yr_raw"], res["yr_dot"]]) - want)) <= 1e-12
        assert np.allclose(res["yr_raw"], np.interp(res["time"], table.times, table.values), atol=1e-15, rtol=0)
    # the CLI builds the same
    assert main(["build", "--reference-table", str(csv_path), "--name", "MyProfile2", "--out", str(tmp_path),
                 "--quiet"]) == 0
    assert validate_fmu(str(tmp_path / "MyProfile2.fmu")) == []


# -- the closed loop (Example 2 tracking a square wave) ------------------------------------------
def _summary(out):
    return json.loads((out / "summary.json").read_text())


@pytest.mark.xdist_group("example2")
def test_filtered_square_keeps_the_band_and_the_raw_one_leaves_it(tmp_path, built_fmus):
    scenario = str(SCENARIOS / "example2-square.toml")
    first_edge = math.pi / 0.5          # frequency 0.5 rad/s, phase pi: the first jump 0 -> 0.4
    common = ["--stop", "8", "--quiet", "--no-figures", "--force"]
    assert main(["run", scenario, "--out", str(tmp_path / "f"), *common]) == 0
    s = _summary(tmp_path / "f")
    assert s["status"] == "ok" and s["max_bound_ratio"] < 0.8
    cols = np.genfromtxt(tmp_path / "f" / "results.csv", delimiter=",", names=True)
    assert np.array_equal(cols["controlleryr"], cols["referenceyr"])   # the controller tracks the FMU's y_r
    assert cols["referenceyr"][0] == 0.0 and cols["referenceyr_raw"][-1] == 0.4
    want = _in_process({"signal": 2, "amplitude": 0.2, "frequency": 0.5, "phase": math.pi, "offset": 0.2, "wn": 2.0,
                        "zeta": 1.0}, list(cols["time"]))
    assert np.max(np.abs(cols["referenceyr"] - want[:, 0])) <= 1e-12
    assert main(["run", scenario, "--out", str(tmp_path / "r"), "--set", "reference.wn=0", *common]) == 3
    s = _summary(tmp_path / "r")
    assert s["status"] == "bound_violated"
    assert first_edge < s["violation_time"] <= first_edge + H        # at the first sample after the edge
    assert s["max_bound_ratio"] > 3


def test_reference_starting_outside_the_band_is_refused_at_initialization(tmp_path, built_fmus, capsys):
    """The master passes reference.yr to controller.yr_in before the controller's initial band check."""
    assert main(["run", str(SCENARIOS / "example2-square.toml"), "--out", str(tmp_path / "o"), "--stop", "1",
                 "--quiet", "--no-figures", "--set", "reference.phase=0", "--set", "reference.offset=0"]) == 2
    err = capsys.readouterr().err
    assert "e1(0) = -0.2 lies outside the prescribed band" in err and "Traceback" not in err
