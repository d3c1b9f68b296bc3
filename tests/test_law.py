"""Backstepping and adaptive laws (docs/equations.md, section 5), the exact theta update, bound detection."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pptc.controller import (Band, BoundViolation, ControllerParameters, PPTCLaw, SampledController,
                        preset)


def _monomials(s, m):
    """P_m(s) of eq. (6) from its definition: every monomial of degree 1..m, by degree, then by the
    lexicographic order of the variable indices (written here without the basis class under test)."""
    import itertools

    return np.array([math.prod(s[j] for j in combo) for degree in range(1, m + 1)
                     for combo in itertools.combinations_with_replacement(range(len(s)), degree)])


def _independent_v(p, t, x, thetas):
    """Spec section 5 written out by hand for the symmetric band, any n."""
    omega = p.w1 * math.exp(-p.w3 * t) + p.w2
    domega = -p.w1 * p.w3 * math.exp(-p.w3 * t)
    e1 = x[0] - (p.yr_amplitude * math.sin(p.yr_frequency * t + p.yr_phase) + p.yr_offset)
    zeta = math.tan(math.pi * e1 / omega)
    ybar = math.pi / (omega * math.cos(math.pi * e1 / omega) ** 2)
    s = [zeta]
    alpha = -(p.k[0] * zeta + thetas[0] @ _monomials(s, p.m)) / ybar + domega / omega * e1
    n = len(p.k)
    for i in range(1, n):
        z = x[i] - alpha
        s.append(z)
        u = -p.k[i] * z - thetas[i] @ _monomials(s, p.m)
        if i == n - 1:
            return u / p.iota_c
        alpha = u


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_law_any_order_matches_hand_written(n):
    rng = np.random.default_rng(n)
    p = ControllerParameters(k=tuple(rng.uniform(1, 5, n)), r=tuple(rng.uniform(0.5, 2, n)), m=2)
    law = PPTCLaw(p, Band.symmetric())
    for _ in range(5):
        t = rng.uniform(0, 20)
        thetas = [rng.normal(size=s) for s in law.sizes]
        x = list(rng.normal(scale=0.3, size=n))
        x[0] = p.yr_amplitude * math.sin(t) + 0.2 * (p.w1 * math.exp(-p.w3 * t) + p.w2) * rng.uniform(-1, 1)
        out = law.evaluate(t, x, thetas)
        assert out.v == pytest.approx(_independent_v(p, t, x, thetas), rel=1e-12)
        assert len(out.z) == n and len(out.alpha) == n - 1 and len(out.g) == n
        # regressors: r1 zeta1 P(s1) and r_i z_i P(s_i)
        assert out.g[0] == pytest.approx([p.r[0] * out.zeta1 * q for q in law.bases[0]([out.zeta1])])


def test_theta_step_is_exact_for_held_regressor():
    p = preset("example1", sigma=(0.1, 0.5, 2.0))
    law = PPTCLaw(p, Band.symmetric())
    rng = np.random.default_rng(1)
    thetas = [rng.normal(size=s) for s in law.sizes]
    g = [rng.normal(size=s) for s in law.sizes]
    h = 0.37
    new = law.theta_step(thetas, g, h)
    for i in range(3):
        sig = p.sigma[i]
        ref = solve_ivp(lambda t, th: g[i] - sig * th, (0, h), thetas[i], rtol=1e-12, atol=1e-14).y[:, -1]
        assert new[i] == pytest.approx(ref, rel=1e-9, abs=1e-11)


def test_bound_violation_at_fraction_with_time():
    p = preset("example2")
    ctrl = SampledController(p)
    t = 3.0
    omega = p.w1 * math.exp(-p.w3 * t) + p.w2
    yr = 0.4 * math.sin(t)
    ctrl.output(t, [yr + 0.998 * omega / 2, 0.0])        # inside: fine
    with pytest.raises(BoundViolation) as info:
        ctrl.output(t, [yr - 0.9991 * omega / 2, 0.0])
    exc = info.value
    assert exc.t == t and exc.ratio == pytest.approx(0.9991) and exc.edge == pytest.approx(-omega / 2)
    assert "t = 3 s" in str(exc)
    with pytest.raises(BoundViolation):                  # well past the edge: still no tan() wrap
        ctrl.output(t, [yr + 1.7 * omega, 0.0])
    loose = SampledController(p.replace(violation_fraction=0.9))
    with pytest.raises(BoundViolation):
        loose.output(t, [yr + 0.95 * omega / 2, 0.0])


def test_controller_state_round_trip():
    ctrl = SampledController(preset("example1"))
    for k in range(20):
        ctrl.output(k * 1e-3, [0.002 * k, 0.1, -0.1])
        ctrl.advance(1e-3)
    saved = ctrl.get_state()
    vs = []
    for _ in range(2):
        ctrl.set_state(saved)
        seq = []
        for k in range(20, 40):
            seq.append(ctrl.output(k * 1e-3, [0.001 * k, 0.2, 0.0]).v)
            ctrl.advance(1e-3)
        vs.append((seq, ctrl.get_state()))
    assert vs[0] == vs[1]


@pytest.mark.parametrize("change, name", [
    (dict(k=(50.0, -10.0, 25.0)), "k2"),
    (dict(k=(50.0, 0.0, 25.0)), "k2"),
    (dict(r=(1.0, 1.2)), "r"),
    (dict(sigma=(0.1, 0.1, float("nan"))), "sigma3"),
    (dict(m=0), "m"),
    (dict(m=2.5), "m"),
    (dict(w1=0.0), "w1"),
    (dict(w2=-0.1), "w2"),
    (dict(w3=0.0), "w3"),
    (dict(iota_c=0.0), "iota_c"),
    (dict(approximator="nn"), "approximator"),
    (dict(band="wide"), "band"),
    (dict(violation_fraction=1.5), "violation_fraction"),
    (dict(rbf_centres=(7, 1, 5)), "rbf_centres2"),
    (dict(rbf_half_widths=(1.0, 0.2)), "rbf_half_width"),
    (dict(rbf_half_widths=(1.0, -0.2, 1.0)), "rbf_half_width2"),
    (dict(yr_amplitude=float("inf")), "yr_amplitude"),
])
def test_bad_parameters_name_the_parameter(change, name):
    with pytest.raises(ValueError, match=name):
        preset("example1", **change)


def test_unknown_parameter_is_a_type_error():
    with pytest.raises(TypeError, match="gain"):
        preset("example1", gain=3)
    with pytest.raises(TypeError, match="gain"):
        preset("example1").replace(gain=3)


def test_order_one_refused():
    with pytest.raises(ValueError, match="n >= 2"):
        ControllerParameters(k=(1.0,), r=(1.0,))


def test_rbf_controller_sizes():
    ctrl = SampledController(preset("example1", approximator="rbf"))
    assert ctrl.law.sizes == [7, 25, 125]
    out = ctrl.output(0.0, [0.0, 0.0, 0.0])
    assert out.v == 0.0
