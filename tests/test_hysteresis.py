"""Backlash-like hysteresis (eq. 2): closed form, orientation, chaining, validation."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pptc.plant import BacklashHysteresis, HysteresisParameters, backlash_move

P = HysteresisParameters()  # hbar = 1, iota = 3.1635, Lambda = 0.345 (Figure 1)


def _ode_reference(k, t_end, t_samples):
    """Integrate eq. (2) for v = k sin(2.5 t), split at the turning points of v."""
    w = 2.5
    turns = [(math.pi / 2 + j * math.pi) / w for j in range(int(t_end * w / math.pi) + 2)]
    bounds = [0.0] + [t for t in turns if t < t_end] + [t_end]

    def rhs(t, a):
        v, dv = k * math.sin(w * t), k * w * math.cos(w * t)
        return [P.hbar * abs(dv) * (P.iota * v - a[0]) + P.Lambda * dv]

    out, aleph = [], 0.0
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        sel = t_samples[(t_samples >= lo) & (t_samples < hi)] if hi < t_end else t_samples[t_samples >= lo]
        sol = solve_ivp(rhs, (lo, hi), [aleph], method="DOP853", rtol=1e-12, atol=1e-14, t_eval=sel, dense_output=False)
        out.extend(sol.y[0])
        aleph = solve_ivp(rhs, (lo, hi), [aleph], method="DOP853", rtol=1e-12, atol=1e-14).y[0, -1]
    return np.array(out)


def _closed_form(k, t_end, t_samples):
    """Chain exact monotone moves through the samples and the turning points."""
    w = 2.5
    turns = [(math.pi / 2 + j * math.pi) / w for j in range(int(t_end * w / math.pi) + 2)]
    events = sorted([(t, False) for t in turns if t < t_end] + [(t, True) for t in t_samples])
    h = BacklashHysteresis()
    out = []
    for t, is_sample in events:
        a = h.move(k * math.sin(w * t))
        if is_sample:
            out.append(a)
    return np.array(out)


@pytest.mark.parametrize("k", [6.5, 4.5, 2.5])
def test_closed_form_matches_ode_figure1(k):
    t = np.linspace(0.0, 8.0, 801)
    ref = _ode_reference(k, 8.0, t)
    exact = _closed_form(k, 8.0, t)
    assert ref.shape == exact.shape
    assert np.max(np.abs(exact - ref)) <= 1e-9


def test_loop_orientation_as_figure1():
    """Rising v runs on the lower branch, falling v on the upper one (counter-clockwise)."""
    h = BacklashHysteresis()
    t = np.linspace(0.0, 4 * math.pi / 2.5, 4001)  # two periods; use the second
    v = 4.5 * np.sin(2.5 * t)
    a = np.array([h.move(vi) for vi in v])
    second = slice(2000, 4001)
    vs, As = v[second], a[second]
    # signed area: oint aleph dv < 0 means counter-clockwise in the (v, aleph) plane
    assert np.sum(0.5 * (As[1:] + As[:-1]) * np.diff(vs)) < -1.0
    rising = np.diff(vs) > 0
    mid = np.argmin(np.abs(vs[:-1]))  # around v = 0: compare branches at the same v
    up = np.interp(0.0, vs[:-1][rising][np.argsort(vs[:-1][rising])], As[:-1][rising][np.argsort(vs[:-1][rising])])
    down = np.interp(0.0, vs[:-1][~rising][np.argsort(vs[:-1][~rising])], As[:-1][~rising][np.argsort(vs[:-1][~rising])])
    assert up < down, (mid, up, down)


def test_reversal_keeps_moving_the_old_way():
    """Right after v turns down, aleph still rises: slope 2 Lambda - iota < 0."""
    h = BacklashHysteresis()
    h.move(20.0)  # far along the rising branch: w is at its asymptote
    a0 = h.aleph
    a1 = h.move(20.0 - 1e-6)
    slope = (a1 - a0) / -1e-6
    assert slope == pytest.approx(2 * P.Lambda - P.iota, rel=1e-4)
    assert a1 > a0


def test_chaining_small_moves_equals_one_move():
    rng = np.random.default_rng(7)
    for _ in range(20):
        v0, v1 = rng.uniform(-10, 10, 2)
        a0 = rng.uniform(-30, 30)
        path = np.linspace(v0, v1, 1001)
        h = BacklashHysteresis(aleph0=a0, v0=v0)
        for v in path[1:]:
            h.move(v)
        one = backlash_move(v0, a0, v1, P)
        assert h.aleph == pytest.approx(one, rel=1e-12, abs=1e-11)


def test_no_move_no_change_and_memory_round_trip():
    h = BacklashHysteresis(aleph0=1.5, v0=0.2)
    assert h.move(0.2) == 1.5
    h.move(3.0)
    mem = h.memory
    h.move(-1.0)
    h.memory = mem
    assert h.memory == mem


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(hbar=0.0), "hbar"),
        (dict(hbar=-1.0), "hbar"),
        (dict(iota=0.3, Lambda=0.345), "iota"),
        (dict(iota=0.345, Lambda=0.345), "iota"),
        (dict(aleph0=float("nan")), "aleph0"),
        (dict(v0=float("inf")), "v0"),
        (dict(Lambda=float("nan")), "Lambda"),
    ],
)
def test_bad_parameters_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        BacklashHysteresis(**kwargs)
