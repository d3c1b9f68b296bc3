"""The batch engine's parts (pptc.batch.law_arrays, pptc.batch.plant_arrays): the array law, RK4 step,
hysteresis jump and actuator limits equal the scalar ones the FMUs run, point by point.

The arithmetic is the same operations in the same order; only numpy's exp, tan and tanh may differ
from math's in the last bit (measured: about 5 % of arguments), so values are compared to a few
ulps and the masks (bound violated, gain lost) exactly.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from pptc.controller import Band, BoundViolation, ControllerParameters, PPTCLaw
from pptc.batch.arraycode import compile_array
from pptc.controller.lawgen import compile_law, law_form
from pptc.plant import ActuatorLimiter, HysteresisParameters, backlash_move, example_description, load_description
from pptc.batch.plant_arrays import BatchPlant, backlash_array_constants, backlash_move_array
from pptc.plant.settings import make_plant, plant_settings

REPO = Path(__file__).resolve().parent.parent

ULPS = 64 * np.finfo(float).eps


def _close(a, b, scale=1.0):
    return abs(a - b) <= ULPS * max(abs(a), abs(b), scale)


@pytest.mark.parametrize("n, m, band", [(2, 3, "symmetric"), (3, 2, "asymmetric"), (4, 3, "symmetric")])
def test_the_array_law_is_the_scalar_law_at_every_point(n, m, band):
    rng = np.random.default_rng(n * 10 + m)
    size = 400
    p = ControllerParameters(k=tuple(rng.uniform(0.5, 60, n)), r=tuple(rng.uniform(0.01, 3, n)), m=m, band=band,
                             w1=0.4, w2=0.05, w3=0.2, yr_amplitude=0.3, delta=0.4,
                             g=tuple(rng.uniform(0.5, 5.0, n)))
    bands = [Band.symmetric() if band == "symmetric" else Band.asymmetric(p.delta, s) for s in rng.normal(size=size)]
    col = lambda attr: np.array([getattr(b, attr) for b in bands])  # noqa: E731
    k = tuple(np.full(size, v) * rng.uniform(0.5, 2, size) for v in p.k)
    evaluate = compile_array(law_form(n, m), [p.w1, p.w2, p.w3, p.yr_amplitude, p.yr_frequency, p.yr_phase,
                                              p.yr_offset, col("lo"), col("hi"), col("a"), col("b"),
                                              p.violation_fraction, *k, *p.r, p.iota_c, *p.g])
    x = [rng.normal(scale=0.1, size=size) for _ in range(n)]
    sizes = PPTCLaw(p, Band.symmetric()).sizes
    thetas = [[rng.normal(size=size) for _ in range(s)] for s in sizes]
    t = 1.7
    out, bad = evaluate(t, x, thetas, None)
    violations = 0
    for j in range(size):
        law = PPTCLaw(ControllerParameters(**{**p.__dict__, "k": tuple(float(ki[j]) for ki in k)}), bands[j])
        one = compile_law(law)
        try:
            ref = one(t, [float(xi[j]) for xi in x], [[float(w[j]) for w in th] for th in thetas])
        except BoundViolation:
            violations += 1
            assert bad[j]
            continue
        assert not bad[j]
        for name in ("v", "e1", "zeta1", "ratio"):
            assert _close(getattr(out, name)[j], getattr(ref, name), 1e-12), (name, j)
        assert all(_close(gi[q][j], ref.g[i][q]) for i, gi in enumerate(out.g) for q in range(len(gi)))
    assert 0 < violations < size


def test_the_array_hysteresis_jump_is_the_exact_jump():
    rng = np.random.default_rng(3)
    size = 2000
    hbar, iota, Lambda = rng.uniform(0.5, 2, size), rng.uniform(2, 4, size), rng.uniform(0.1, 1, size)
    v0, aleph0 = rng.normal(size=size), rng.normal(size=size)
    v1 = np.where(rng.random(size) < 0.1, v0, rng.normal(size=size))       # some points do not move
    got = backlash_move_array(v0, aleph0, v1, *backlash_array_constants(hbar, iota, Lambda))
    for j in range(size):
        want = backlash_move(float(v0[j]), float(aleph0[j]), float(v1[j]), HysteresisParameters(hbar[j], iota[j], Lambda[j]))
        assert _close(got[j], want), j
        if v0[j] == v1[j]:
            assert got[j] == aleph0[j]


@pytest.mark.parametrize("plant", ["example1", "example2", "gains3", "arm_limited"])
def test_the_array_plant_steps_as_the_scalar_plant(plant):
    desc = example_description(plant) if plant.startswith("example") else \
        load_description(REPO / "scenarios" / "plants" / f"{plant}.toml")
    rng = np.random.default_rng(len(plant))
    size, h = 50, 1e-3
    base = plant_settings(desc)
    draws = [{**base, "hbar": base["hbar"] * rng.uniform(0.5, 1.5), "iota": base["iota"] * rng.uniform(0.7, 1.3),
              **{f"x{i}_0": rng.normal(scale=0.1) for i in range(1, desc.order + 1)},
              **{p: v * rng.uniform(0, 2) for p, v in desc.parameters.items()}} for _ in range(size)]
    scalars = [make_plant(desc, d) for d in draws]
    signs = None if scalars[0].gain_signs is None else [[s.gain_signs[i] for s in scalars] for i in range(desc.order)]
    batch = BatchPlant(desc, {k: [d[k] for d in draws] for k in base}, size, 0.0, h, signs)
    for k in range(40):
        t = k * h
        v = rng.normal(scale=2.0, size=size)
        applied = batch.applied_for(v)
        aleph = batch.aleph_for(applied)
        batch.hold(applied, aleph)
        failed = batch.step(t, h)
        assert not failed.any()
        for j, one in enumerate(scalars):
            assert _close(applied[j], one.applied_for(float(v[j])))
            assert _close(aleph[j], one.set_input(float(v[j])), 1.0)
            x = one.step(t, h)
            # aleph may differ in its last bit (exp); over 40 steps that moves x by far less than 1e-13
            assert all(abs(batch.x[i][j] - x[i]) <= 1e-13 * max(1.0, abs(x[i])) for i in range(desc.order)), (k, j)


def test_a_lost_gain_and_a_blow_up_are_reported_for_their_points_only():
    desc = load_description(REPO / "scenarios" / "plants" / "gains3.toml")
    base = plant_settings(desc)
    size = 3
    settings = {**{k: [v] * size for k, v in base.items()}}
    batch = BatchPlant(desc, settings, size, 0.0, 1e-3, [[1.0] * size, [1.0] * size, [1.0, -1.0, 1.0]])
    batch.x[0] = np.array([0.0, 0.0, np.inf])
    with np.errstate(all="ignore"):         # the point that is not finite computes NaNs, as in the loop
        failed = batch.step(0.0, 1e-3)
    assert failed.tolist() == [False, True, True]   # point 1: g3 > 0 against sign -1; point 2: not finite


def test_the_array_limits_are_the_limiter():
    rng = np.random.default_rng(5)
    desc = load_description(REPO / "scenarios" / "plants" / "arm_limited.toml")
    base = plant_settings(desc)
    size = 30
    batch = BatchPlant(desc, {k: [v] * size for k, v in base.items()}, size, 0.0, 1e-3, [[1.0] * size] * 2)
    limiters = [ActuatorLimiter(**{k: base[k] for k in desc.limits}) for _ in range(size)]
    for k in range(20):
        v = rng.normal(scale=5.0, size=size)
        applied = batch.applied_for(v)
        batch.hold(applied, batch.aleph_for(applied))
        batch.t = (k + 1) * 1e-3
        assert [float(a) for a in applied] == [lim.apply(float(vj), k * 1e-3) for lim, vj in zip(limiters, v)]
    assert math.isfinite(float(applied.sum()))
