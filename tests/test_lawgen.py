"""The generated straight-line law (controller.lawgen) is the generic law, to the bit."""

import math

import numpy as np
import pytest

from pptc.controller import Band, BoundViolation, ControllerParameters, PPTCLaw, preset
from pptc.controller.lawgen import compile_law, compile_theta_step


def _same(a, b):
    """Equal floats, bit for bit (including the sign of zero and NaN payload-free equality)."""
    return math.copysign(1.0, a) == math.copysign(1.0, b) and (a == b or (math.isnan(a) and math.isnan(b)))


def _outputs_equal(fast, slow):
    assert all(_same(getattr(fast, k), getattr(slow, k)) for k in ("v", "yr", "e1", "zeta1", "omega", "ratio"))
    assert len(fast.z) == len(slow.z) and all(map(_same, fast.z, slow.z))
    assert len(fast.alpha) == len(slow.alpha) and all(map(_same, fast.alpha, slow.alpha))
    assert [len(g) for g in fast.g] == [len(g) for g in slow.g]
    assert all(_same(a, b) for ga, gb in zip(fast.g, slow.g) for a, b in zip(ga, gb))


CONFIGS = [(n, m, band) for n in (2, 3, 4, 8) for m in (1, 2, 3) for band in ("symmetric", "asymmetric")] + \
          [(3, 4, "symmetric"), (2, 5, "asymmetric")]


@pytest.mark.parametrize("n, m, band", CONFIGS)
def test_generated_law_is_the_generic_law(n, m, band):
    rng = np.random.default_rng(100 * n + 10 * m + (band == "asymmetric"))
    p = ControllerParameters(k=tuple(rng.uniform(0.5, 60, n)), r=tuple(rng.uniform(0.01, 3, n)), m=m,
                             w1=rng.uniform(0.1, 1), w2=rng.uniform(0.01, 0.1), w3=rng.uniform(0.01, 1),
                             iota_c=rng.uniform(1, 5), yr_amplitude=rng.uniform(0, 1), yr_frequency=rng.uniform(0, 3),
                             yr_phase=rng.uniform(-3, 3), yr_offset=rng.uniform(-0.1, 0.1), band=band,
                             delta=rng.uniform(0.1, 1))
    for b in ([Band.symmetric()] if band == "symmetric" else [Band.asymmetric(p.delta, 0.1),
                                                             Band.asymmetric(p.delta, -0.1)]):
        law = PPTCLaw(p, b)
        fast = compile_law(law)
        violations = 0
        for _ in range(300):
            t = float(rng.uniform(0, 60))
            x = [float(v) for v in rng.normal(scale=0.3, size=n)]
            thetas = [[float(v) for v in rng.normal(scale=rng.choice([0.0, 1.0, 10.0]), size=s)] for s in law.sizes]
            yr = None if rng.random() < 0.5 else float(rng.normal(scale=0.3))
            try:
                slow = law.evaluate(t, x, thetas, yr=yr)
            except BoundViolation as exc:
                violations += 1
                with pytest.raises(BoundViolation) as info:
                    fast(t, x, thetas, yr)
                assert (info.value.t, info.value.e1, info.value.edge, info.value.ratio) == \
                       (exc.t, exc.e1, exc.edge, exc.ratio)
                continue
            _outputs_equal(fast(t, x, thetas, yr), slow)
        assert 0 < violations < 300       # both branches were exercised


def test_zero_weights_keep_the_sign_of_zero():
    """theta = 0 (the start of every run): sum() starts from the integer 0, the generated code from 0.0."""
    law = PPTCLaw(preset("example2"), Band.symmetric())
    thetas = [[0.0] * s for s in law.sizes]
    for x in ([0.0, 0.0], [-0.0, -0.0], [1e-3, -1e-3]):
        _outputs_equal(compile_law(law)(0.0, x, thetas, None), law.evaluate(0.0, x, thetas))


@pytest.mark.parametrize("sizes", [[3, 9], [3, 9, 19], [1, 2, 3, 4, 5]])
def test_generated_theta_step_is_the_generic_update(sizes):
    rng = np.random.default_rng(len(sizes))
    n = len(sizes)
    p = ControllerParameters(k=(1.0,) * n, r=(1.0,) * n, sigma=tuple(rng.uniform(0.01, 2, n)))
    law = PPTCLaw(p, Band.symmetric())
    step = compile_theta_step(sizes)
    for h in (1e-3, 7.3e-3, 0.1):
        thetas = [[float(v) for v in rng.normal(size=s)] for s in sizes]
        g = [[float(v) for v in rng.normal(size=s)] for s in sizes]
        E, F = law.step_coefficients(h)
        assert step(thetas, g, E, F) == law.theta_step(thetas, g, h)


def test_rbf_keeps_the_generic_law():
    law = PPTCLaw(preset("example1", approximator="rbf"), Band.symmetric())
    assert compile_law(law) is None
