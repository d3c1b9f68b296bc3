"""Plant models and the one-step integrator (eq. 1 with aleph held)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pptc.plant import (BacklashHysteresis, HystereticPlant, StrictFeedbackModel, make_model, parse_description,
                   rk4_advance, substeps_for)
from pptc.plant.integrate import rk4_advance_generic


def Example1Model(disturbance=None):
    return make_model("example1", disturbance)


def DuffingHolmesModel(disturbance=None):
    return make_model("example2", disturbance)


@pytest.mark.parametrize("model_cls, scale, aleph_max", [
    (Example1Model, (0.5, 10.0, 8.0), 310.0),   # the ranges the closed loop visits
    (DuffingHolmesModel, (1.0, 3.0), 40.0),
])
def test_step_matches_solve_ivp(model_cls, scale, aleph_max):
    model = model_cls()
    rng = np.random.default_rng(3)
    h = 1e-3
    worst = 0.0
    for _ in range(40):
        x0 = list(rng.uniform(-1, 1, model.order) * np.array(scale))
        aleph = rng.uniform(-aleph_max, aleph_max)
        t0 = rng.uniform(0.0, 50.0)
        p = HystereticPlant(model, BacklashHysteresis(), x0, t0)
        p.hysteresis.aleph = aleph
        x1 = p.step(t0, h)
        ref = solve_ivp(lambda t, x: model.rhs(t, x, aleph), (t0, t0 + h), x0,
                        method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
        worst = max(worst, float(np.max(np.abs(np.array(x1) - ref))))
    assert worst <= 1e-9


def _eq81(t, x, a, d=(0.7, 0.04, 0.1)):
    """The paper's eq. (81), typed here from the paper, independently of the description files."""
    return [x[1] - 1.5 * x[0] + d[0] * math.sin(t), x[2] - x[0] + d[1] * math.sin(t),
            a - 50.0 * x[2] + d[2] * math.sin(t)]


def _eq82(t, x, a, d=(0.4, 0.01)):
    """The paper's eq. (82), the Duffing-Holmes oscillator."""
    return [x[1] + d[0] * math.sin(t), a - 2.0 * x[0] - x[1] - x[0] ** 3 + d[1] * math.sin(t)]


@pytest.mark.parametrize("name, reference", [("example1", _eq81), ("example2", _eq82)])
def test_shipped_descriptions_are_the_papers_plants(name, reference):
    m = make_model(name)
    rng = np.random.default_rng(0)
    for _ in range(200):
        x = list(rng.normal(scale=3.0, size=m.order))
        t, a = rng.uniform(0, 50), rng.normal(scale=100)
        assert m.rhs(t, x, a) == pytest.approx(reference(t, x, a), rel=1e-13, abs=1e-13)


def test_substeps():
    assert substeps_for(1e-3, 2.5e-4) == 4
    assert substeps_for(1e-3, 1e-3) == 1
    assert substeps_for(1e-2, 1e-3) == 10
    assert substeps_for(1.5e-3, 1e-3) == 2
    with pytest.raises(ValueError, match="max_substep"):
        substeps_for(1e-3, 0.0)


def ChainOfIntegrators():
    """A new plant from data, with no change to the integrator: x1' = x2, x2' = aleph."""
    return StrictFeedbackModel(parse_description({"name": "double_integrator", "f": ["0", "0"]}))


def test_new_plant_needs_no_integrator_change():
    p = HystereticPlant(ChainOfIntegrators(), BacklashHysteresis(), x0=[1.0, 0.5])
    aleph = p.set_input(2.0)
    t, h = 0.0, 0.01
    for k in range(100):
        p.step(t + k * h, h)
    T = 1.0
    assert p.x[0] == pytest.approx(1.0 + 0.5 * T + 0.5 * aleph * T * T, rel=1e-13)
    assert p.x[1] == pytest.approx(0.5 + aleph * T, rel=1e-13)


def test_input_jump_then_constant_aleph():
    p = HystereticPlant(Example1Model())
    a = p.set_input(1.0)
    assert a == pytest.approx(BacklashHysteresis().move(1.0))
    p.step(0.0, 1e-3)
    assert p.aleph == a            # aleph does not move inside the step
    assert p.set_input(1.0) == a   # the same input: no jump


def test_state_round_trip_is_exact():
    p = HystereticPlant(DuffingHolmesModel(), x0=[0.1, -0.2])
    for k in range(50):
        p.set_input(math.sin(0.1 * k))
        p.step(k * 1e-3, 1e-3)
    saved = p.get_state()
    runs = []
    for _ in range(2):
        p.set_state(saved)
        xs = []
        for k in range(50, 80):
            p.set_input(math.cos(0.1 * k))
            xs.append(tuple(p.step(k * 1e-3, 1e-3)))
        runs.append((xs, p.get_state()))
    assert runs[0] == runs[1]


@pytest.mark.parametrize("build, match", [
    (lambda: make_model("example9"), "example9"),
    (lambda: Example1Model(disturbance=(0.1, 0.2)), "disturbance"),
    (lambda: Example1Model(disturbance=(0.1, float("nan"), 0.1)), "d2"),
    (lambda: HystereticPlant(Example1Model(), x0=[0.0, 0.0]), "x0"),
    (lambda: HystereticPlant(Example1Model(), x0=[0.0, float("inf"), 0.0]), "x2"),
    (lambda: HystereticPlant(Example1Model(), max_substep=0.0), "max_substep"),
])
def test_bad_plant_parameters(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_rk4_fourth_order():
    """Global error of rk4_advance falls 16x per halving on x' = -x."""
    def rhs(t, x, a):
        return [-x[0]]
    errs = []
    for sub in (5, 10):
        x = rk4_advance(rhs, 0.0, [1.0], 0.0, 1.0, sub)
        errs.append(abs(x[0] - math.exp(-1.0)))
    assert 14.0 < errs[0] / errs[1] < 18.0


@pytest.mark.parametrize("model_cls", [Example1Model, DuffingHolmesModel])
def test_unrolled_rk4_is_bit_identical_to_generic(model_cls):
    m = model_cls()
    rng = np.random.default_rng(2)
    for _ in range(50):
        x = list(rng.normal(size=m.order))
        t, a, sub = rng.uniform(0, 50), rng.normal(scale=50), int(rng.integers(1, 6))
        assert rk4_advance(m.rhs, t, x, a, 1e-3, sub) == rk4_advance_generic(m.rhs, t, x, a, 1e-3, sub)
