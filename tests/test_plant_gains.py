"""Input gains g_i of plant descriptions: x_i' = f_i + g_i x_{i+1} + tau_i,
x_n' = f_n + g_n aleph + tau_n; without g (or with every g_i = 1) today's code; a g_i that reaches 0
or changes sign during a run is a controllability loss naming the gain, the time and the state."""

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmu_harness import Instance
from tree_walk import walk
from pptc.cli import main
from pptc.plant import (ControllabilityLoss, DescriptionError, HystereticPlant, StrictFeedbackModel, load_description,
                        parse_description)
from pptc.plant.expressions import parse_expression
from pptc.plant.integrate import rk4_advance_generic

H = 1e-3
GAINS3 = {"name": "G3", "f": ["-0.5*x1", "-x1 - 0.2*x2", "-2*x3 + 0.1*x1*x2"],
          "g": ["1", "1 + 0.5*cos(x1)", "2 + sin(x2)"], "tau": ["d*sin(t)", "0", "0.1*cos(t)"],
          "parameters": {"d": 0.1}}
CROSSING = {"name": "Crossing", "f": ["0", "-0.1*x2"], "g": ["1", "1 - x1"]}
"""x2' = (1 - x1) aleph - 0.1 x2: pushed by a positive aleph, x1 passes 1, where g_2 changes sign."""


def _with(**changes):
    return {k: v for k, v in {**GAINS3, **changes}.items() if v is not None}


@pytest.mark.parametrize("data, where, message", [
    (_with(g=["1", "1"]), "g", "array of 3 expressions"),
    (_with(g="1"), "g", "array of 3 expressions"),
    (_with(g=["x2", "1", "1"]), "g[0] (g_1)", "g_1 may depend on x1 only and t"),
    (_with(g=["1", "1 + x3", "1"]), "g[1] (g_2)", "g_2 may depend on x1..x2 only and t"),
    (_with(g=["1", "1", "cos(x4)"]), "g[2] (g_3)", "unknown name 'x4'"),
    (_with(g=["1", "1", "sine(x2)"]), "g[2] (g_3)", "did you mean 'sin'?"),
    (_with(g=["1", "x1.real", "1"]), "g[1] (g_2)", "attribute access"),
    (_with(g=["1", "x1 - 0.5", "1"], x0=[0.5, 0, 0]), "g[1] (g_2)", "non-zero"),
    (_with(g=["1", "1", "x3"]), "g[2] (g_3)", "is 0.0 at t = 0"),
    (_with(g=["1", "1", "d - 0.1"]), "g[2] (g_3)", "not controllable"),
    (_with(g=["1", "1", "log(x1)"]), "g", "cannot be evaluated at t = 0"),
])
def test_gain_errors_name_the_key(data, where, message):
    with pytest.raises(DescriptionError) as info:
        parse_description(data, "my.toml")
    err = info.value
    assert err.where == where and message in err.problem, str(err)
    assert str(err).startswith(f"my.toml: {where}: ") and "\n" not in str(err)


@pytest.mark.parametrize("f, where, used, allowed", [
    (["x2", "0", "0"], "f[0] (f_1)", "uses x2", "f_1 may depend on x1 only ("),
    (["0", "0.5*cos(x1)*x3", "0"], "f[1] (f_2)", "uses x3", "f_2 may depend on x1..x2 only ("),
])
def test_a_state_beyond_the_row_points_to_the_gains(f, where, used, allowed):
    """A term in x_(i+1) in f_i is what g_i is for: the message says so and shows the row of the
    strict-feedback form with its gain (the plant is one), rather than only "strict-feedback form";
    "x1..x1" is "x1 only"."""
    with pytest.raises(DescriptionError) as info:
        parse_description(_with(f=f), "my.toml")
    err = info.value
    assert err.where == where and used in err.problem and allowed in err.problem, str(err)
    k = int(where[-2])
    assert f"the strict-feedback form, eq. 1: x{k}' = f_{k} + g_{k}*x{k + 1} + tau_{k})" in err.problem
    assert f"a gain on x{k + 1} goes in the key g (g_{k}, default 1)" in err.problem and "x1..x1" not in err.problem


@pytest.mark.parametrize("data", [
    {"f": ["-1.5*x1", "-x1", "-50*x3"], "tau": ["d*sin(t)", "0.04*sin(t)", "0.1*sin(t)"], "parameters": {"d": 0.7}},
    {"f": ["0", "-2*x1 - x2 - x1**3"], "tau": ["0.4*sin(t)", "0.01*sin(t)"]},
    {"f": ["abs(x1) - x1", "tanh(x1*x2)", "sqrt(1 + x3**2) - exp(-x1**2)", "0", "-x5"],
     "tau": ["cos(t)", "0", "sin(2*t) + sin(2*t)", "0", "b"], "parameters": {"b": 0.3}},
])
def test_unit_gains_are_todays_code(data):
    """g_i = 1 written in any way is not written at all: the same source, the same data, as without g."""
    without = parse_description({"name": "P", **data})
    n = without.order
    for ones in (["1"] * n, [1] * n, ["1.0"] + ["1"] * (n - 1)):
        with_ones = parse_description({"name": "P", **data, "g": ones})
        assert not with_ones.has_gains and with_ones.to_data() == without.to_data()
        assert with_ones.rhs_source() == without.rhs_source()
        assert with_ones.make_advance is not None and "_lost" not in with_ones.rhs_source()
        assert (StrictFeedbackModel(with_ones).advance(0.3, [0.1] * n, 2.0, H, 3)
                == StrictFeedbackModel(without).advance(0.3, [0.1] * n, 2.0, H, 3))




@pytest.mark.parametrize("data", [
    GAINS3,
    {"f": ["0", "-(grav/l)*sin(x1) - b/(m*l**2)*x2"], "g": ["1", "1/(m*l**2)"],
     "parameters": {"m": 1.0, "l": 0.5, "b": 0.1, "grav": 9.81}},
    {"f": ["0", "x1", "0", "-x4"], "g": ["2 + t", "1 + x1**2 - 0.5*x2", "exp(x3) + cos(x1)", "3 - sin(x4) + x1*x2"],
     "tau": ["0", "sin(t)", "0", "0"]},
])
def test_generated_code_with_gains_is_equation_1(data):
    desc = parse_description({"name": "P", **data})
    model, n = StrictFeedbackModel(desc), desc.order
    names = {f"x{i}" for i in range(1, n + 1)} | set(desc.parameters) | {"t"}
    f, g, tau = ([parse_expression(text, names).tree for text in texts] for texts in (desc.f, desc.g, desc.tau))
    rng = np.random.default_rng(22)
    for _ in range(300):
        x = list(rng.normal(scale=0.5, size=n))
        t, aleph = float(rng.uniform(0, 50)), float(rng.normal(scale=30))
        env = {**desc.parameters, **{f"x{i + 1}": xi for i, xi in enumerate(x)}, "t": t}
        nxt = x[1:] + [aleph]
        want = [walk(f[i], env) + walk(g[i], env) * nxt[i] + walk(tau[i], env) for i in range(n)]
        assert model.rhs(t, x, aleph) == pytest.approx(want, rel=1e-13, abs=1e-13)
        assert model.gains(t, x) == pytest.approx([walk(gi, env) for gi in g], rel=1e-15)
        signs = [math.copysign(1.0, v) for v in model.gains(t, x)]
        h, substeps = float(rng.choice([1e-3, 2.5e-4])), int(rng.integers(1, 4))
        assert model.checked_advance(signs)(t, x, aleph, h, substeps) == rk4_advance_generic(model.rhs, t, x, aleph,
                                                                                            h, substeps)


def test_a_gain_that_changes_sign_is_a_controllability_loss():
    """The loss is reported at the first RK4 substep start where g_2 <= 0 (found here by plain RK4 substeps
    without any check), with that time and state; the plant keeps the state of the step's start."""
    desc = parse_description({**CROSSING, "max_substep": 2.5e-4})
    plant = HystereticPlant(StrictFeedbackModel(desc))
    assert plant.gain_signs == (1.0, 1.0)
    aleph = plant.set_input(1.0)
    k, before = 0, None
    with pytest.raises(ControllabilityLoss) as info:
        for k in range(20000):
            before = list(plant.x)
            plant.step(k * H, H)
    loss = info.value
    assert plant.x == before
    rhs, x, j = StrictFeedbackModel(desc).rhs, [0.0, 0.0], 0
    while 1.0 - x[0] > 0.0:
        x = rk4_advance_generic(rhs, j * 2.5e-4, x, aleph, 2.5e-4, 1)
        j += 1
    assert loss.gain == 2 and loss.x == pytest.approx(x, rel=1e-12) and loss.t == pytest.approx(j * 2.5e-4, rel=1e-12)
    assert loss.value == 1.0 - loss.x[0] <= 0.0 and k * H <= loss.t < (k + 1) * H
    message = str(loss)
    assert "g_2" in message and f"t = {loss.t:.9g} s" in message and f"x1 = {loss.x[0]:.9g}" in message
    assert f"x2 = {loss.x[1]:.9g}" in message and "\n" not in message


def test_a_gain_that_is_zero_at_the_start_refuses_to_start():
    desc = parse_description({**CROSSING, "x0": [0.5, 0.0]})
    with pytest.raises(ValueError, match=r"g_2 = 0.0 at the start t = 0 s \(x1 = 1, x2 = 0\)"):
        HystereticPlant(StrictFeedbackModel(desc), x0=[1.0, 0.0])


def _build(tmp_path, data: dict, fmi=2):
    lines = [f"{k} = {v!r}".replace("'", '"') for k, v in data.items() if not isinstance(v, dict)]
    for table in (k for k, v in data.items() if isinstance(v, dict)):
        lines.append(f"[{table}]")
        lines += [f"{k} = {v!r}".replace("'", '"') for k, v in data[table].items()]
    path = tmp_path / f"{data['name']}.toml"
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / f"fmus{fmi}"           # --out names the folder, FMI 3.0 too
    assert main(["build", "--plant", str(path), "--out", str(out), "--quiet", "--fmi", str(fmi)]) == 0
    return out / f"{data['name']}.fmu"


def test_the_fmu_reports_a_controllability_loss_and_discards_the_step(tmp_path):
    """One RK4 substep per step: the loss is found at the start of the first step whose start has
    g_2 = 1 - x1 <= 0; the message names g_2, that time and that x; the step is discarded."""
    fmu = _build(tmp_path, {**CROSSING, "parameters": {}})
    with Instance(fmu, "crossing") as plant:
        plant.set({"v": 1.0 / 3.1635})
        status, history = None, []
        for k in range(20000):
            history.append(plant.get(["x1", "x2"]))
            try:
                plant.fmu.doStep(k * H, H)
            except FMICallException as exc:
                status = exc.status
                break
        assert status == 2     # fmi2Discard
        errors = [r.message for r in plant.log.records if r.status >= 3]
        assert len(errors) == 1, errors
        x1, x2 = history[-1]
        assert 1.0 - x1 <= 0.0 < 1.0 - history[-2][0]
        assert errors[0].startswith("controllability lost: input gain g_2 = ")
        assert f"at t = {k * H:.9g} s (x1 = {x1:.9g}, x2 = {x2:.9g})" in errors[0]
        assert errors[0].endswith(f"step from t = {k * H:.9g} s discarded")


def test_the_fmu_refuses_a_zero_gain_at_initialization(tmp_path):
    fmu = _build(tmp_path, {"name": "Kgain", "f": ["0", "-x2"], "g": ["k", "1"], "parameters": {"k": 1.0}})
    with Instance(fmu, "kgain", initialize=False) as plant:
        with pytest.raises(FMICallException) as info:
            plant.initialize({"k": 0.0})
        assert info.value.status == 3 and plant.errored
        errors = [r.message for r in plant.log.records if r.status >= 3]
        assert any("invalid parameter" in e and "g_1 = 0.0 at the start" in e for e in errors), errors
        assert "g_1 = 0.0 at the start" in plant.error_message()


def test_scenario_plants_with_gains_load():
    from pathlib import Path

    plants = Path(__file__).resolve().parent.parent / "scenarios" / "plants"
    arm = load_description(plants / "arm.toml")
    assert arm.has_gains and arm.make_gains()(0.0, [0.0, 0.0]) == [1.0, 4.0]
    gains3 = load_description(plants / "gains3.toml")
    g = gains3.make_gains()
    assert g(0.0, [0.0, 0.0, 0.0]) == [1.0, 1.5, 2.0] and g(0.0, [math.pi, -math.pi / 2, 0.0]) == [1.0, 0.5, 1.0]


@pytest.fixture(scope="module")
def arm_fmus(tmp_path_factory):
    """scenarios/plants/arm_limited.toml (gain 1/(m l^2), units, limits) built by pptc, the same model written by
    hand with pythonfmu (tests/fmus_by_hand/pptc_hand_arm.py), and the order-2 controller FMU."""
    import sys
    from pathlib import Path

    from pythonfmu import FmuBuilder

    from pptc.fmubuild.unload_hook import disable_unload_hook

    out = tmp_path_factory.mktemp("arm_fmus")
    arm = Path(__file__).resolve().parent.parent / "scenarios" / "plants" / "arm_limited.toml"
    assert main(["build", "--plant", str(arm), "--only", "PptcControllerN2", "--out", str(out), "--quiet"]) == 0
    saved = list(sys.path)
    try:
        hand = Path(FmuBuilder.build_FMU(Path(__file__).parent / "fmus_by_hand" / "pptc_hand_arm.py", dest=out,
                                         needsExecutionTool=False))
    finally:
        sys.path[:] = saved
    disable_unload_hook(hand)
    return {"ours": out / "ArmPlantLimited.fmu", "hand": hand, "controller": out / "PptcControllerN2.fmu"}


def test_the_arm_from_its_description_is_the_arm_written_by_hand(arm_fmus):
    """Open loop, a command that hits both ends of the range and the rate limit: x to 1e-12."""
    t = H * np.arange(6000)
    v = 2.5 * np.sin(2.0 * t) + 0.8 * np.sign(np.sin(9.0 * t))
    runs = []
    for name in ("ours", "hand"):
        with Instance(arm_fmus[name], name) as plant:
            vr_v, vr = plant.vr(["v"]), plant.vr(["x1", "x2", "v_applied"])
            rows = []
            for k, vk in enumerate(v):
                plant.fmu.setReal(vr_v, [float(vk)])
                plant.fmu.doStep(k * H, H)
                rows.append(plant.fmu.getReal(vr))
        runs.append(np.array(rows))
    ours, hand = runs
    assert np.max(np.abs(ours[:, :2] - hand[:, :2])) <= 1e-12 and np.max(np.abs(ours[:, 0])) > 0.1
    applied = hand[:, 2]    # after each step the hand-written FMU shows the value it applied
    assert np.sum(applied == 1.5) > 100 and np.sum(applied == -1.5) > 100
    assert np.sum(np.isclose(np.abs(np.diff(applied)), 50.0 * H, rtol=1e-9, atol=0.0)) > 100


def test_the_arm_in_closed_loop_is_the_arm_written_by_hand(arm_fmus):
    """Closed loop with the order-2 controller FMU (the design of scenarios/arm-limited.toml): x to 1e-12."""
    from fmu_harness import closed_loop

    design = {"k1": 20.0, "k2": 80.0, "r1": 5.0, "r2": 5.0, "iota_c": 12.654, "yr_amplitude": 0.5}
    runs = []
    for name in ("ours", "hand"):
        with Instance(arm_fmus[name], name) as plant, Instance(arm_fmus["controller"], "ctrl", design) as ctrl:
            runs.append(np.array(closed_loop(plant, ctrl, 2, H, 5000)))
    ours, hand = runs
    assert np.max(np.abs(ours[:, 1:3] - hand[:, 1:3])) <= 1e-12 and np.max(np.abs(ours[:, 1])) > 0.4   # x1, x2
    assert np.max(np.abs(ours[:, 3] - hand[:, 3])) <= 1e-9          # v (the controller's, from those x)


def test_a_gain_that_cannot_be_evaluated_at_the_start_is_named():
    desc = parse_description({"name": "Arm", "f": ["0", "-x2"], "g": ["1", "1/(m*l**2)"],
                              "parameters": {"m": 1.0, "l": 0.5}})
    with pytest.raises(ValueError, match=r"input gains cannot be evaluated at the start t = 0 s .*ZeroDivisionError"):
        HystereticPlant(StrictFeedbackModel(desc, {"m": 0.0}))
    with pytest.raises(DescriptionError, match=r"g: cannot be evaluated at t = 0 .*division by zero"):
        parse_description({"name": "Arm", "f": ["0", "-x2"], "g": ["1", "1/(m*l**2)"],
                           "parameters": {"m": 0.0, "l": 0.5}})


@pytest.mark.parametrize("scenario", ["arm.toml", "gains3.toml"])
def test_the_gain_scenarios_run_in_closed_loop_in_fmi2_and_fmi3(tmp_path, monkeypatch, scenario):
    """pptc run (the fmpy-based master) of the shipped scenarios with input gains, 3 s, FMI 2.0 and 3.0: status
    ok, the funnel held, the same numbers."""
    import csv
    import json
    from pathlib import Path

    monkeypatch.setenv("PPTC_FMU_DIR", str(tmp_path / "fmus"))
    source = Path(__file__).resolve().parent.parent / "scenarios" / scenario
    text = source.read_text().replace('fmu = "plants/', f'fmu = "{source.parent}/plants/')
    tables = {}
    for fmi in (2, 3):
        path = tmp_path / f"fmi{fmi}.toml"
        path.write_text(text.replace("[experiment]\n", f"[experiment]\nfmi = {fmi}\n"))
        out = tmp_path / f"run{fmi}"
        assert main(["run", str(path), "--stop", "3", "--out", str(out), "--quiet", "--no-figures"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert summary["status"] == "ok" and summary["max_bound_ratio"] < 0.999
        assert ("/fmi3/" in summary["fmus"]["plant"]) == (fmi == 3)
        with open(out / "results.csv") as fh:
            tables[fmi] = list(csv.DictReader(fh))
    assert tables[2] == tables[3] and len(tables[2]) == 3001
    assert max(abs(float(r["plant.x1"])) for r in tables[2]) > 0.2
