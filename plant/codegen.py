"""Compile the right-hand side of eq. (1) from checked plant-description expressions.

For a plant of order n the generated function is, in the notation of eq. (1)::

    rhs(t, x, aleph) = [g1 x2 + f1 + tau1, ..., g_{n-1} xn + f_{n-1} + tau_{n-1}, gn aleph + fn + taun]

A g_i that is the number 1 (the default) is not written at all: the row is ``x_{i+1} + f_i +
tau_i``, the code of a plant without gains, so such plants give the same bits as before gains
existed. The source is printed by :class:`pptc.plant.expressions.Emitter` from trees that
:func:`pptc.plant.expressions.parse_expression` has checked against its whitelist;
the user's text itself is never executed. Each top-level sum in f_i and tau_i
is appended term by term (``x2 - 1.5*x1 + d1*sin(t)``), which is the same
arithmetic in the same order as a hand-written line, and a function call that
occurs more than once (``sin(t)`` in several tau_i) is computed once per call of
``rhs``. Parameters are bound when the function is made (:func:`make_rhs`), so
the hot path reads only locals.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from .expressions import FUNCTIONS, Emitter, Expression, additive_terms
from .gains import controllability_lost
from .rows import is_unit_gain

__all__ = ["rhs_source", "make_rhs", "advance_source", "gains_source"]

_FUNCTION_OBJECTS = {name: (abs if name == "abs" else getattr(math, name)) for name in FUNCTIONS}


def _either(scalar, array):
    """``scalar`` for a float (a function of t alone: the scalar plant's bits), ``array`` for an array."""
    def function(value):
        return scalar(value) if value.__class__ is float else array(value)
    return function


_ARRAY_FUNCTIONS = {name: _either(_FUNCTION_OBJECTS[name], getattr(np, {"atan": "arctan"}.get(name, name)))
                    for name in FUNCTIONS}


def _gained(g, n: int) -> list:
    """The g_i trees that are not the number 1 (None where g_i is 1), n entries."""
    if g is None:
        return [None] * n
    return [None if is_unit_gain(expr) else expr.tree for expr in g]


def _any_gain(gains) -> bool:
    """True if any g_i (of :func:`_gained`'s list) is not the number 1."""
    return any(tree is not None for tree in gains)


def _emitter(names: dict, trees) -> Emitter:
    emitter = Emitter(names)
    for tree in trees:
        if tree is not None:
            emitter.count(tree)
    return emitter


def _rows(emitter, f, tau, gains, state: Sequence[str], held=None) -> list[str]:
    """Row i: ``[g_i *] x_{i+1} + f_i + tau_i`` (``aleph`` last), term by term; ``held[i]``: a local
    already holding g_i."""
    n = len(f)
    rows = []
    for i in range(n):
        first = state[i + 1] if i < n - 1 else "aleph"
        if gains[i] is not None:
            factor = held[i] if held else emitter.emit_factor(gains[i])
            first = f"{factor} * {first}"
        rows.append(emitter.emit_sum(first, additive_terms(f[i].tree) + additive_terms(tau[i].tree)))
    return rows


def rhs_source(f: Sequence[Expression], tau: Sequence[Expression], parameters: Sequence[str],
               g: Sequence[Expression] | None = None) -> str:
    """Python source of ``_make(p_<name>, ...)`` returning ``rhs(t, x, aleph)``.

    Parameters
    ----------
    f, tau : sequence of Expression
        Checked f_1..f_n and tau_1..tau_n.
    parameters : sequence of str
        Parameter names, in the order ``_make`` takes them.
    g : sequence of Expression, optional
        Checked input gains g_1..g_n (None: all 1).
    """
    n = len(f)
    gains = _gained(g, n)
    xs = [f"x{i}" for i in range(1, n + 1)]
    emitter = _emitter(_names(xs, "t", parameters), [e.tree for e in list(f) + list(tau)] + gains)
    lines = _rows(emitter, f, tau, gains, xs)
    args = ", ".join(f"p_{p}" for p in parameters)
    body = [f"def _make({args}):",
            "    def rhs(t, x, aleph):",
            f"        {', '.join(xs)}, = x"]
    body += [f"        {a}" for a in emitter.assignments]
    body.append("        return [" + ", ".join(lines) + "]")
    body.append("    return rhs")
    return "\n".join(body) + "\n"


def gains_source(g: Sequence[Expression], parameters: Sequence[str]) -> str:
    """Python source of ``_make(p_<name>, ...)`` returning ``gains(t, x) -> [g_1, ..., g_n]``."""
    xs = [f"x{i}" for i in range(1, len(g) + 1)]
    emitter = _emitter(_names(xs, "t", parameters), [e.tree for e in g])
    values = [emitter.emit(e.tree) for e in g]
    body = [f"def _make({', '.join(f'p_{p}' for p in parameters)}):",
            "    def gains(t, x):",
            f"        {', '.join(xs)}, = x"]
    body += [f"        {a}" for a in emitter.assignments]
    body += ["        return [" + ", ".join(values) + "]", "    return gains"]
    return "\n".join(body) + "\n"


def _names(state: Sequence[str], time: str, parameters) -> dict:
    names = {f"x{i + 1}": s for i, s in enumerate(state)}
    names["t"] = time
    names.update({p: f"p_{p}" for p in parameters})
    return names


def _stage(f, tau, gains, parameters, k: str, state, time, check: bool, array: bool = False) -> list[str]:
    """The lines of one RK4 stage: ``k_i = dx_i/dt`` at ``state``, ``time``; with ``check``, each g_i
    (not 1) held in ``_g<i>`` and compared with its sign at the start (:mod:`pptc.plant.gains`); with
    ``array`` too, the points where one is lost are added to the mask ``_bad`` instead of raising."""
    n = len(f)
    emitter = _emitter(_names(state, time, parameters), [e.tree for e in list(f) + list(tau)] + gains)
    held, checks = None, []
    if check and _any_gain(gains):
        held = [None if tree is None else f"_g{i + 1}" for i, tree in enumerate(gains)]
        for i, tree in enumerate(gains):
            if tree is not None and array:
                checks += [f"_g{i + 1} = {emitter.emit(tree)}", f"_bad = _bad | (_g{i + 1} * _s{i + 1} <= 0.0)"]
            elif tree is not None:
                checks += [f"_g{i + 1} = {emitter.emit(tree)}", f"if _g{i + 1} * _s{i + 1} <= 0.0:",
                           f"    _lost({i + 1}, _g{i + 1}, {time}, ({', '.join(state)},))"]
    rows = _rows(emitter, f, tau, gains, state, held)
    return emitter.assignments + checks + [f"{k}_{i + 1} = {row}" for i, row in enumerate(rows)]


def advance_source(f: Sequence[Expression], tau: Sequence[Expression], parameters: Sequence[str],
                   g: Sequence[Expression] | None = None, array: bool = False) -> str:
    """Python source of ``_make(p_<name>, ...)`` returning ``advance(t0, x, aleph, h, substeps)``.

    :func:`pptc.plant.integrate.rk4_advance` with this right-hand side written into it: the same four
    stages on the same equal substeps, the same arithmetic in the same order (stage states
    ``x + half k1``, ``x + half k2``, ``x + hs k3``; the update ``x + hs/6 (k1 + 2 (k2 + k3) + k4)``),
    without a function call per stage. Bit-identical to the generic RK4 (tested). With input gains
    (a g_i other than 1), ``_make`` takes the signs ``_s1..._sn`` of the gains at the start after the
    parameters, and each substep checks the gains first (:mod:`pptc.plant.gains`).

    With ``array``, the same lines over a batch of points (:mod:`pptc.plant.batch`): states, aleph and
    parameters may be numpy arrays with one entry per point, and ``advance`` returns ``(x, bad)``, with
    ``bad`` the points whose gains were lost in a substep (False without gains) instead of raising.
    """
    n = len(f)
    gains = _gained(g, n)
    xs = [f"x{i}" for i in range(1, n + 1)]
    args = [f"p_{p}" for p in parameters] + ([f"_s{i}" for i in range(1, n + 1)] if _any_gain(gains) else [])
    body = [f"def _make({', '.join(args)}):",
            "    def advance(t0, x, aleph, h, substeps):",
            "        hs = h / substeps",
            "        half = 0.5 * hs",
            "        sixth = hs / 6.0",
            f"        {', '.join(xs)}, = x",
            "        for j in _range(substeps):",
            "            t = t0 + j * hs"]
    if array:
        body.insert(-2, "        _bad = False")
    stages = [("k1", xs, "t", None, None),
              ("k2", [f"a{i}" for i in range(1, n + 1)], "ta", "half", "k1"),
              ("k3", [f"b{i}" for i in range(1, n + 1)], "ta", "half", "k2"),
              ("k4", [f"c{i}" for i in range(1, n + 1)], "tb", "hs", "k3")]
    for k, state, time, step, previous in stages:
        if k == "k2":
            body.append("            ta = t + half")
        if k == "k4":
            body.append("            tb = t + hs")
        if previous is not None:
            body += [f"            {state[i]} = {xs[i]} + {step} * {previous}_{i + 1}" for i in range(n)]
        body += [f"            {line}" for line in _stage(f, tau, gains, parameters, k, state, time, k == "k1", array)]
    for i in range(n):
        j = i + 1
        body.append(f"            {xs[i]} = {xs[i]} + sixth * (k1_{j} + 2.0 * (k2_{j} + k3_{j}) + k4_{j})")
    body.append(f"        return [{', '.join(xs)}]" + (", _bad" if array else ""))
    body.append("    return advance")
    return "\n".join(body) + "\n"


def make_rhs(source: str, parameter_values: Sequence[float], array: bool = False) -> Callable:
    """Compile :func:`rhs_source`'s (or :func:`advance_source`'s, :func:`gains_source`'s) output and bind
    the parameter values (and, for an advance with gains, the gains' signs after them).

    The namespace holds only the whitelisted functions (and ``range`` for the substep loop, and the
    controllability report of :mod:`pptc.plant.gains`): no other built-ins.

    With ``array`` (an ``array=True`` source), the functions are numpy's and the values may be arrays
    with one entry per point (floats stay floats).
    """
    namespace = {"__builtins__": {}, "_range": range, "_lost": controllability_lost}
    namespace.update({f"_f_{name}": fn for name, fn in (_ARRAY_FUNCTIONS if array else _FUNCTION_OBJECTS).items()})
    exec(compile(source, "<plant description>", "exec"), namespace)  # noqa: S102 - our own printed source
    if array:
        return namespace["_make"](*[v if isinstance(v, np.ndarray) else float(v) for v in parameter_values])
    return namespace["_make"](*[float(v) for v in parameter_values])
