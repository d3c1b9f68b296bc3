"""Plant models and the one-step integrator (eq. 1 with aleph held)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from plant import (BacklashHysteresis, DuffingHolmesModel, Example1Model, HystereticPlant,
                   StrictFeedbackModel, make_model, rk4_advance, substeps_for)
from plant.integrate import rk4_advance_generic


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


def test_generic_rhs_equals_unrolled():
    rng = np.random.default_rng(0)
    for cls in (Example1Model, DuffingHolmesModel):
        m = cls()
        for _ in range(10):
            x = list(rng.normal(size=m.order))
            t, a = rng.uniform(0, 10), rng.normal()
            assert StrictFeedbackModel.rhs(m, t, x, a) == pytest.approx(m.rhs(t, x, a), rel=1e-15, abs=1e-15)


def test_substeps():
    assert substeps_for(1e-3, 2.5e-4) == 4
    assert substeps_for(1e-3, 1e-3) == 1
    assert substeps_for(1e-2, 1e-3) == 10
    assert substeps_for(1.5e-3, 1e-3) == 2
    with pytest.raises(ValueError, match="max_substep"):
        substeps_for(1e-3, 0.0)


class ChainOfIntegrators(StrictFeedbackModel):
    """A new plant added without touching the integrator: x1' = x2, x2' = aleph."""

    name = "double_integrator"
    order = 2
    default_disturbance = (0.0, 0.0)

    def drift(self, x):
        return [0.0, 0.0]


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
