"""The two oracles on the paper's examples (docs/equations.md, sections 6-8).

Heavy tests of one example share an xdist group, so that the references they share (the session
fixtures ``continuous_run`` and ``sampled_run``, tests/conftest.py) are computed once per worker.
"""

import cmath

import numpy as np
import pytest

from oracle_runs import SPEC_TABLE, STAT_KEYS
from pptc.oracle import make_case, simulate_continuous, simulate_sampled, summarize
from pptc.oracle.continuous import ClosedLoopODE

EXAMPLES = [pytest.param(n, marks=pytest.mark.xdist_group(n)) for n in ("example1", "example2")]


def _funnel_held(res):
    return bool(np.all(np.abs(res.e1) < res.omega / 2))


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_continuous_keeps_funnel_and_matches_spec_table(name, continuous_run):
    res = continuous_run(name)
    assert res.status == "ok" and res.time[-1] == pytest.approx(50.0)
    assert _funnel_held(res)
    stats = summarize(res)
    for key, (value, tol) in zip(STAT_KEYS, SPEC_TABLE[name]):
        assert abs(stats[key] - value) <= tol, (key, stats[key], value)


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_sampled_keeps_funnel_and_matches_reference(name, continuous_run, sampled_run):
    res = sampled_run(name, 1e-3)
    assert res.status == "ok" and len(res.time) == 50001
    assert _funnel_held(res)
    s, c = summarize(res), summarize(continuous_run(name))
    # bound ratio within 2.5 % and RMS within 1 % of the continuous reference
    assert s["max_bound_ratio"] == pytest.approx(c["max_bound_ratio"], rel=0.025)
    assert s["rms_e1"] == pytest.approx(c["rms_e1"], rel=0.01)
    for key, (value, tol) in zip(STAT_KEYS[:2], SPEC_TABLE[name][:2]):
        assert abs(s[key] - value) <= tol, (key, s[key], value)


@pytest.mark.slow
def test_example1_startup_peaks_match(continuous_run, sampled_run):
    """Example 1's peaks are at start-up (t ~ 0.06 s): sampled within 0.5 % of continuous."""
    s, c = summarize(sampled_run("example1", 1e-3)), summarize(continuous_run("example1"))
    assert s["max_abs_v"] == pytest.approx(c["max_abs_v"], rel=5e-3)
    assert s["max_abs_aleph"] == pytest.approx(c["max_abs_aleph"], rel=5e-3)


@pytest.mark.slow
@pytest.mark.xdist_group("example2")
def test_example2_oscillation_peaks_converge_first_order(continuous_run, sampled_run):
    """Example 2's peaks sit in the hysteresis-driven oscillation; sampling raises them by O(h)."""
    ref = summarize(continuous_run("example2"))
    d = [summarize(sampled_run("example2", h))["max_abs_aleph"] - ref["max_abs_aleph"] for h in (1e-3, 5e-4)]
    assert d[0] > 0 and d[1] > 0
    assert 1.5 < d[0] / d[1] < 2.6


@pytest.mark.slow
@pytest.mark.parametrize("name", EXAMPLES)
def test_sampled_approaches_continuous(name, continuous_run, sampled_run):
    """Over 0..10 s the max error in e1 falls at least 5x from h = 1e-3 to 1e-4."""
    ref = continuous_run(name)
    m = 10001
    errs = []
    for h in (1e-3, 1e-4):
        res = sampled_run(name, h, 10.0)
        stride = int(round(1e-3 / h))
        assert res.time[::stride][:m] == pytest.approx(ref.time[:m], abs=1e-9)
        errs.append(np.max(np.abs(res.e1[::stride][:m] - ref.e1[:m])))
    assert errs[0] / errs[1] >= 5.0, errs


@pytest.mark.xdist_group("example2")
def test_example2_coarse_step_is_a_clean_bound_violation():
    res = simulate_sampled(make_case("example2"), 1e-2, 100.0)
    assert res.status == "bound_violated"
    assert 25.0 < res.violation_time < 100.0   # chaotic: a window, not a time
    assert res.violation_ratio >= 0.999
    assert f"t = {res.violation_time:.9g} s" in res.message
    assert res.time[-1] == pytest.approx(res.violation_time - 1e-2)   # rows before it are kept
    assert _funnel_held(res) and np.all(np.isfinite(res.v))


def test_rbf_on_example2_leaves_the_band_in_both_oracles():
    """Spec section 8: the RBF variant leaves the band on Example 2 at about 0.7 s."""
    case = make_case("example2", approximator="rbf")
    c = simulate_continuous(case, 5.0)
    s = simulate_sampled(case, 1e-3, 5.0)
    assert c.status == s.status == "bound_violated"
    assert 0.6 < c.violation_time < 0.8 and abs(s.violation_time - c.violation_time) < 5e-3


@pytest.mark.slow
@pytest.mark.xdist_group("example1")
def test_rbf_on_example1_keeps_the_band():
    res = simulate_sampled(make_case("example1", approximator="rbf"), 1e-3, 50.0)
    assert res.status == "ok" and _funnel_held(res)
    assert summarize(res)["rms_e1"] == pytest.approx(5.4e-3, abs=0.1e-3)


def test_continuous_event_stops_at_the_fraction():
    """m = 2 on Example 2 blows up at about 1.1 s (docs/equations.md, section 4): the event catches it at 0.999."""
    res = simulate_continuous(make_case("example2", m=2), 3.0)
    assert res.status == "bound_violated" and 0.9 < res.violation_time < 1.3
    assert res.violation_ratio == pytest.approx(0.999, abs=1e-6)


@pytest.mark.parametrize("name", ["example1", "example2"])
def test_complex_step_dv_dt_matches_central_difference(name):
    ode = ClosedLoopODE(make_case(name))
    rng = np.random.default_rng(11)
    for _ in range(5):
        t = rng.uniform(0.0, 10.0)
        x = rng.normal(scale=0.05, size=ode.n)
        x[0] += ode.law.ref(t)
        thetas = [rng.normal(scale=0.5, size=s).tolist() for s in ode.law.sizes]
        aleph = rng.normal()
        out = ode.law.evaluate(t, x, thetas)
        dx = np.array(ode.model.rhs(t, list(x), aleph))
        dth = ode.law.theta_rate(thetas, out.g)
        y = np.concatenate([x, [aleph], *thetas])
        daleph = ode(t, y)[ode.n]

        def v_at(eps):
            return ode.law.evaluate(t + eps, x + eps * dx,
                                    [np.add(th, eps * np.array(d)) for th, d in zip(thetas, dth)]).v

        fd = (v_at(1e-6) - v_at(-1e-6)) / 2e-6
        hp = ode.hyst
        expected = hp.hbar * abs(fd) * (hp.iota * out.v - aleph) + hp.Lambda * fd
        assert daleph == pytest.approx(expected, rel=1e-6, abs=1e-6)
        # and the complex step itself
        xc = [x[i] + 1e-30j * dx[i] for i in range(ode.n)]
        vc = ode.law.evaluate(t + 1e-30j, xc, [np.add(th, 1e-30j * np.array(d)) for th, d in zip(thetas, dth)],
                              fn=cmath, check=False).v
        assert vc.imag / 1e-30 == pytest.approx(fd, rel=1e-6, abs=1e-8)


def test_asymmetric_band_admits_an_initial_error_outside_the_symmetric_one():
    """e1(0) = 0.3 > omega(0)/2 = 0.175: refused by the symmetric band, kept by (-delta, 1) omega."""
    from dataclasses import replace

    from pptc.controller import InitialErrorOutsideBand

    with pytest.raises(InitialErrorOutsideBand):
        simulate_sampled(replace(make_case("example2"), x0=(0.3, 0.0)), 1e-3, 1.0)
    res = simulate_sampled(replace(make_case("example2", band="asymmetric"), x0=(0.3, 0.0)), 1e-3, 20.0)
    assert res.status == "ok"
    assert np.all((res.e1 > -0.5 * res.omega) & (res.e1 < res.omega))
