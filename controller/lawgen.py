"""Straight-line code for the MTN-PPTC law of one configuration, generated from the generic law.

:meth:`pptc.controller.law.PPTCLaw.evaluate` loops over the n networks, builds each MTN basis
P_m(s^(i)) (eq. 6) as a list and takes ``sum(map(mul, theta, P))``; per communication point
that bookkeeping costs more than the arithmetic. For one configuration (order n, MTN order m,
band, reference, gains) this module prints the same computation as one function without loops
and compiles it once:

- every monomial of eq. 6 is computed once for all networks, by the same parent-times-variable
  chain as :class:`pptc.controller.basis.MTNBasis` (a monomial's parent does not depend on the
  network's dimension, so the values are the same floats);
- each ``theta^T P`` is written ``0.0 + t0*p0 + t1*p1 + ...``, which is what ``sum`` computes
  (it starts from the integer 0 and adds left to right);
- every other expression is the generic one, operand for operand (eqs. 10, 14, 20, 23-69).

So the results are bit-identical to the generic law (``tests/test_lawgen.py`` checks random
states, weights, references, both bands and the bound violation). The generic law stays the
definition: it is what the continuous-time oracle differentiates by complex step, and what the
RBF approximator uses. :func:`compile_theta_step` does the same for the exact theta update of
docs/equations.md, section 6.
"""

from __future__ import annotations

import functools
import itertools
import math

import numpy as np

from .errors import BoundViolation
from .law import LawOutput, PPTCLaw

__all__ = ["law_source", "compile_law", "array_law_factory", "theta_step_source", "compile_theta_step"]


def _basis_combos(d: int, m: int):
    """The combos of network with ``d`` inputs, in :class:`MTNBasis` order (degree, then lexicographic)."""
    return [c for degree in range(1, m + 1) for c in itertools.combinations_with_replacement(range(d), degree)]


def law_source(n: int, m: int, array: bool = False, rbf_sizes=None) -> str:
    """Python source of ``_make(constants) -> evaluate(t, x, thetas, yr=None)`` for order n, MTN order m.

    With ``array``, the same computation over a batch of points (:mod:`pptc.controller.batch`): every
    value may be a numpy array with one entry per point, the band's side is chosen by ``_where``
    instead of ``if``, and ``evaluate`` returns ``(LawOutput, bad)`` with ``bad`` the points at or past
    the detection fraction of the edge instead of raising (their other outputs are not to be used).
    Every arithmetic line is the scalar one, character for character.

    With ``rbf_sizes`` (the number of RBFs of each network), the law of the RBF approximator: network
    i's basis is ``basis<i>([zeta1, z2, .., z_i])`` (``_make`` takes the bases last), the rest as for
    the MTN (``sum(map(mul, theta, P))`` is the same left-to-right sum from 0)."""
    name = {}

    def mono(combo):
        return name.setdefault(combo, f"m{len(name)}")

    rbf = rbf_sizes is not None
    lines = [
        "def _make(w1, w2, w3, amp, freq, phase, offset, lo, hi, a, b, vf, k, r, iota_c" + (", bases):" if rbf else "):"),
        f"    {', '.join(f'k{i}' for i in range(n))}, = k",
        f"    {', '.join(f'r{i}' for i in range(n))}, = r",
        "    def evaluate(t, x, thetas, yr=None):",
        "        ex = _exp(-w3 * t)",
        "        omega = w1 * ex + w2",
        "        if yr is None:",
        "            yr = amp * _sin(freq * t + phase) + offset",
        f"        {', '.join(f'x{i}' for i in range(n))}, = x",
        "        e1 = x0 - yr",
    ]
    if array:
        lines += ["        ratio = _where(e1 >= 0.0, e1 / (hi * omega), e1 / (lo * omega))",
                  "        bad = ratio >= vf"]
    else:
        lines += ["        ratio = e1 / (hi * omega) if e1 >= 0.0 else e1 / (lo * omega)",
                  "        if ratio >= vf:",
                  "            raise _BoundViolation(float(t), float(e1), hi * omega if e1 >= 0 else lo * omega, ratio, vf)"]
    lines += [
        "        arg = (e1 / omega - b) / a",
        "        c = _cos(arg)",
        "        zeta1 = _tan(arg)",
        "        ybar = 1.0 / (a * omega * c * c)",
        f"        {', '.join(f'th{i}' for i in range(n))}, = thetas",
    ]
    if rbf:
        lines.insert(3, f"    {', '.join(f'basis{i}' for i in range(n))}, = bases")
    state = {"done": set(), "g": [], "alphas": [], "name": name, "mono": mono}
    for i in range(n):
        lines += _rbf_network_lines(i, n, rbf_sizes[i], state) if rbf else _network_lines(i, n, m, state)
    g_names, alphas = state["g"], state["alphas"]
    z_list = ", ".join(["e1"] + [f"z{i}" for i in range(1, n)])
    lines.append(f"        return _LawOutput(v, yr, e1, zeta1, omega, [{z_list}], [{', '.join(alphas)}], "
                 f"[{', '.join(g_names)}], ratio){', bad' if array else ''}")
    lines.append("    return evaluate")
    return "\n".join(lines) + "\n"


def _network_lines(i: int, n: int, m: int, state: dict) -> list[str]:
    """The lines of network ``i`` of the law (eqs. 23-69): z_i, the monomials not computed yet, the
    weights' dot product, the regressor of the theta update, and alpha_{i+1} (or v for the last)."""
    mono, done = state["mono"], state["done"]
    s_names = ["zeta1"] + [f"z{j}" for j in range(1, n)]
    combos = _basis_combos(i + 1, m)
    lines = [f"        z{i} = x{i} - alpha"] if i > 0 else []
    for combo in combos:          # the monomials this network needs that are not computed yet
        if combo in done:
            continue
        done.add(combo)
        if len(combo) == 1:
            lines.append(f"        {mono(combo)} = {s_names[combo[0]]}")
        else:
            lines.append(f"        {mono(combo)} = {mono(combo[:-1])} * {s_names[combo[-1]]}")
    weights = [f"a{i}_{j}" for j in range(len(combos))]
    lines.append(f"        {', '.join(weights)}, = th{i}")
    lines.append(f"        dot = 0.0 + {' + '.join(f'{w} * {mono(c)}' for w, c in zip(weights, combos))}")
    lines.append(f"        cg = r{i} * {'zeta1' if i == 0 else f'z{i}'}")
    lines.append(f"        g{i} = [{', '.join(f'cg * {mono(c)}' for c in combos)}]")
    state["g"].append(f"g{i}")
    return lines + _alpha_lines(i, n, state)


def _alpha_lines(i: int, n: int, state: dict) -> list[str]:
    """alpha_{i+1} (eqs. 23-61), or v for the last network (eq. 69), from ``dot`` = theta_i^T P(s_i)."""
    if i == 0:
        # omega' = -w1 w3 exp(-w3 t) (eq. 10): the same exp as omega's, computed once
        state["alphas"].append("alpha1")
        return ["        alpha = -(k0 * zeta1 + dot) / ybar + (-w1 * w3 * ex / omega) * e1", "        alpha1 = alpha"]
    if i < n - 1:
        state["alphas"].append(f"alpha{i + 1}")
        return [f"        u = -k{i} * z{i} - dot", "        alpha = u", f"        alpha{i + 1} = u"]
    return [f"        u = -k{i} * z{i} - dot", "        v = u / iota_c"]


def _rbf_network_lines(i: int, n: int, size: int, state: dict) -> list[str]:
    """The lines of network ``i`` with an RBF basis of ``size`` functions (:func:`law_source`)."""
    s_names = ["zeta1"] + [f"z{j}" for j in range(1, n)]
    lines = [f"        z{i} = x{i} - alpha"] if i > 0 else []
    basis = [f"q{i}_{j}" for j in range(size)]
    lines.append(f"        {', '.join(basis)}, = basis{i}([{', '.join(s_names[:i + 1])}])")
    weights = [f"a{i}_{j}" for j in range(size)]
    lines.append(f"        {', '.join(weights)}, = th{i}")
    lines.append(f"        dot = 0.0 + {' + '.join(f'{w} * {q}' for w, q in zip(weights, basis))}")
    lines.append(f"        cg = r{i} * {'zeta1' if i == 0 else f'z{i}'}")
    lines.append(f"        g{i} = [{', '.join(f'cg * {q}' for q in basis)}]")
    state["g"].append(f"g{i}")
    return lines + _alpha_lines(i, n, state)


def compile_law(law: PPTCLaw):
    """``evaluate(t, x, thetas, yr=None) -> LawOutput``: :meth:`PPTCLaw.evaluate` (real arguments,
    ``check=True``) as straight-line code, or None when the law uses the RBF approximator.

    Raises :class:`~pptc.controller.errors.BoundViolation` exactly where the generic law does.
    """
    p = law.params
    if p.approximator != "mtn":
        return None
    band = law.band
    return _law_factory(p.order, p.m)(p.w1, p.w2, p.w3, p.yr_amplitude, p.yr_frequency, p.yr_phase, p.yr_offset,
                              band.lo, band.hi, band.a, band.b, p.violation_fraction, tuple(p.k), tuple(p.r),
                              p.iota_c)


@functools.lru_cache(maxsize=None)
def _law_factory(n: int, m: int):
    """The compiled ``_make`` for order n and MTN order m (compiled once per process)."""
    namespace = {"__builtins__": {"float": float}, "_exp": math.exp, "_sin": math.sin, "_cos": math.cos,
                 "_tan": math.tan, "_LawOutput": LawOutput, "_BoundViolation": BoundViolation}
    exec(compile(law_source(n, m), f"<law n={n} m={m}>", "exec"), namespace)  # noqa: S102 - our own source
    return namespace["_make"]


def _either(scalar, array):
    """``scalar`` (math's) for a float, ``array`` (numpy's) for an array: a value that is the same for
    every point (omega(t), the internal y_r with the same settings) gets the scalar law's bits."""
    def function(value):
        return scalar(value) if value.__class__ is float else array(value)
    return function


@functools.lru_cache(maxsize=None)
def array_law_factory(n: int, m: int, rbf_sizes: tuple | None = None):
    """The compiled ``_make`` of :func:`law_source` with ``array=True`` (numpy's exp, sin, cos, tan and
    where for arrays, math's for floats), compiled once per process: ``_make(w1, w2, w3, amp, freq, phase, offset, lo, hi, a, b, vf,
    k, r, iota_c)`` takes floats or arrays with one entry per point (and, with ``rbf_sizes``, the bases
    last: :class:`pptc.controller.batch.ArrayRBF` per network)."""
    namespace = {"__builtins__": {}, "_exp": _either(math.exp, np.exp), "_sin": _either(math.sin, np.sin),
                 "_cos": _either(math.cos, np.cos), "_tan": _either(math.tan, np.tan),
                 "_where": np.where, "_LawOutput": LawOutput}
    exec(compile(law_source(n, m, array=True, rbf_sizes=rbf_sizes), f"<array law n={n} m={m}>", "exec"),  # noqa: S102
         namespace)
    return namespace["_make"]


def theta_step_source(sizes) -> str:
    """Python source of ``step(thetas, g, E, F) -> new thetas``: theta_i <- E_i theta_i + F_i g_i."""
    n = len(sizes)
    lines = ["def step(thetas, g, E, F):",
             f"    {', '.join(f'E{i}' for i in range(n))}, = E",
             f"    {', '.join(f'F{i}' for i in range(n))}, = F",
             f"    {', '.join(f'th{i}' for i in range(n))}, = thetas",
             f"    {', '.join(f'g{i}' for i in range(n))}, = g"]
    rows = []
    for i, size in enumerate(sizes):
        lines.append(f"    {', '.join(f't{i}_{j}' for j in range(size))}, = th{i}")
        lines.append(f"    {', '.join(f'q{i}_{j}' for j in range(size))}, = g{i}")
        rows.append("[" + ", ".join(f"E{i} * t{i}_{j} + F{i} * q{i}_{j}" for j in range(size)) + "]")
    lines.append(f"    return [{', '.join(rows)}]")
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=None)
def _step_factory(sizes: tuple):
    namespace = {"__builtins__": {}}
    exec(compile(theta_step_source(list(sizes)), "<theta step>", "exec"), namespace)  # noqa: S102 - our own source
    return namespace["step"]


def compile_theta_step(sizes):
    """``step(thetas, g, E, F)``: the exact theta update of :meth:`PPTCLaw.theta_step` for weight vectors
    of ``sizes``, unrolled (E, F from :meth:`PPTCLaw.step_coefficients`)."""
    return _step_factory(tuple(sizes))
