"""Fixed-step integration of the plant over one communication step.

Inside a communication step the hysteresis output aleph is constant (zero-order
hold on v, docs/equations.md, section 6), so the plant is a smooth ODE in x alone. It is
advanced with the classical fourth-order Runge-Kutta method on ``substeps``
equal substeps; substep times are ``t0 + j * (h / substeps)`` from an integer
counter, never accumulated.

The number of substeps is ``ceil(h / max_substep)``, where each model states its
``max_substep``: 2.5e-4 s for Example 1 (its -50 x3 mode, h * 50 = 0.05 at
h = 1e-3, is what needs it) and 1e-3 s for Example 2. Measured in
``tests/test_plant.py``: at h = 1e-3 the error in x against scipy ``solve_ivp``
(DOP853, rtol 1e-12) is about 1e-10 for Example 1 (4 substeps; 3e-8 with one)
and 1e-13 for Example 2 (one substep), over random states and aleph covering
what the closed loop visits.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

__all__ = ["substeps_for", "rk4_advance", "rk4_advance_generic", "MAX_SUBSTEPS"]

Rhs = Callable[[float, Sequence[float], float], list]


def substeps_for(h: float, max_substep: float) -> int:
    """Number of equal substeps of length <= ``max_substep`` covering a step ``h``.

    A relative slack of 1e-9 keeps ``h`` an exact multiple from rounding up
    (h = 1e-3, max_substep = 2.5e-4 gives 4, not 5).
    """
    if not h > 0:
        raise ValueError(f"communication step h must be > 0, got {h}")
    if not max_substep > 0:
        raise ValueError(f"parameter max_substep must be > 0, got {max_substep}")
    n = h / max_substep * (1.0 - 1e-9)
    if not n <= MAX_SUBSTEPS:
        raise ValueError(f"parameter max_substep = {max_substep!r} gives {n:.3g} RK4 substeps per step of {h!r} s; "
                         f"at most {MAX_SUBSTEPS} (max_substep >= {h / MAX_SUBSTEPS:.3g} s for this step)")
    return max(1, math.ceil(n))


MAX_SUBSTEPS = 10_000
"""Most RK4 substeps in one communication step: the substep sets a step's work, so a tiny
``max_substep`` (1e-300) would never return."""


def rk4_advance(
    rhs: Rhs, t0: float, x0: Sequence[float], aleph: float, h: float, substeps: int = 1
) -> list[float]:
    """Advance ``x' = rhs(t, x, aleph)`` from ``t0`` to ``t0 + h`` with aleph held.

    Dispatches to a hand-unrolled version for n = 2 and n = 3 (the same arithmetic in
    the same order as :func:`rk4_advance_generic`, so bit-identical results) and to the
    generic one otherwise. The FMUs advance a description's plant by its generated RK4
    (:func:`pptc.plant.codegen.advance_source`); this serves the in-process oracles.
    """
    n = len(x0)
    if n == 3:
        return _rk4_3(rhs, t0, x0, aleph, h, substeps)
    if n == 2:
        return _rk4_2(rhs, t0, x0, aleph, h, substeps)
    return rk4_advance_generic(rhs, t0, x0, aleph, h, substeps)


def _rk4_3(rhs, t0, x0, aleph, h, substeps):
    hs = h / substeps
    half = 0.5 * hs
    sixth = hs / 6.0
    a, b, c = x0
    for j in range(substeps):
        t = t0 + j * hs
        k1a, k1b, k1c = rhs(t, (a, b, c), aleph)
        k2a, k2b, k2c = rhs(t + half, (a + half * k1a, b + half * k1b, c + half * k1c), aleph)
        k3a, k3b, k3c = rhs(t + half, (a + half * k2a, b + half * k2b, c + half * k2c), aleph)
        k4a, k4b, k4c = rhs(t + hs, (a + hs * k3a, b + hs * k3b, c + hs * k3c), aleph)
        a = a + sixth * (k1a + 2.0 * (k2a + k3a) + k4a)
        b = b + sixth * (k1b + 2.0 * (k2b + k3b) + k4b)
        c = c + sixth * (k1c + 2.0 * (k2c + k3c) + k4c)
    return [a, b, c]


def _rk4_2(rhs, t0, x0, aleph, h, substeps):
    hs = h / substeps
    half = 0.5 * hs
    sixth = hs / 6.0
    a, b = x0
    for j in range(substeps):
        t = t0 + j * hs
        k1a, k1b = rhs(t, (a, b), aleph)
        k2a, k2b = rhs(t + half, (a + half * k1a, b + half * k1b), aleph)
        k3a, k3b = rhs(t + half, (a + half * k2a, b + half * k2b), aleph)
        k4a, k4b = rhs(t + hs, (a + hs * k3a, b + hs * k3b), aleph)
        a = a + sixth * (k1a + 2.0 * (k2a + k3a) + k4a)
        b = b + sixth * (k1b + 2.0 * (k2b + k3b) + k4b)
    return [a, b]


def rk4_advance_generic(
    rhs: Rhs, t0: float, x0: Sequence[float], aleph: float, h: float, substeps: int = 1
) -> list[float]:
    """Advance ``x' = rhs(t, x, aleph)`` from ``t0`` to ``t0 + h`` with aleph held.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x, aleph) -> list`` (plain floats), e.g. a model's ``rhs``.
    t0 : float
        Start of the step.
    x0 : sequence of float
        State at ``t0``.
    aleph : float
        Hysteresis output, constant over the step.
    h : float
        Step length (> 0).
    substeps : int
        Number of equal RK4 substeps (>= 1).

    Returns
    -------
    list of float
        State at ``t0 + h``.
    """
    hs = h / substeps
    half = 0.5 * hs
    sixth = hs / 6.0
    x = list(x0)
    n = len(x)
    r = range(n)
    for j in range(substeps):
        t = t0 + j * hs
        k1 = rhs(t, x, aleph)
        k2 = rhs(t + half, [x[i] + half * k1[i] for i in r], aleph)
        k3 = rhs(t + half, [x[i] + half * k2[i] for i in r], aleph)
        k4 = rhs(t + hs, [x[i] + hs * k3[i] for i in r], aleph)
        x = [x[i] + sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) for i in r]
    return x
