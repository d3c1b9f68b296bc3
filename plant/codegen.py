"""Compile the right-hand side of eq. (1) from checked plant-description expressions.

For a plant of order n the generated function is, in the notation of eq. (1)::

    rhs(t, x, aleph) = [x2 + f1 + tau1, ..., xn + f_{n-1} + tau_{n-1}, aleph + fn + taun]

The source is printed by :class:`pptc.plant.expressions.Emitter` from trees that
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

from .expressions import FUNCTIONS, Emitter, Expression, additive_terms

__all__ = ["rhs_source", "make_rhs", "advance_source"]

_FUNCTION_OBJECTS = {name: (abs if name == "abs" else getattr(math, name)) for name in FUNCTIONS}


def _locals(order: int, parameters: Sequence[str]) -> dict[str, str]:
    names = {f"x{i}": f"x{i}" for i in range(1, order + 1)}
    names["t"] = "t"
    names.update({p: f"p_{p}" for p in parameters})
    return names


def rhs_source(f: Sequence[Expression], tau: Sequence[Expression], parameters: Sequence[str]) -> str:
    """Python source of ``_make(p_<name>, ...)`` returning ``rhs(t, x, aleph)``.

    Parameters
    ----------
    f, tau : sequence of Expression
        Checked f_1..f_n and tau_1..tau_n.
    parameters : sequence of str
        Parameter names, in the order ``_make`` takes them.
    """
    n = len(f)
    emitter = Emitter(_locals(n, parameters))
    for expr in list(f) + list(tau):
        emitter.count(expr.tree)
    lines = []
    for i in range(n):
        first = f"x{i + 2}" if i < n - 1 else "aleph"
        lines.append(emitter.emit_sum(first, additive_terms(f[i].tree) + additive_terms(tau[i].tree)))
    args = ", ".join(f"p_{p}" for p in parameters)
    unpack = ", ".join(f"x{i}" for i in range(1, n + 1))
    body = [f"def _make({args}):",
            "    def rhs(t, x, aleph):",
            f"        {unpack}, = x"]
    body += [f"        {a}" for a in emitter.assignments]
    body.append("        return [" + ", ".join(lines) + "]")
    body.append("    return rhs")
    return "\n".join(body) + "\n"


def _derivatives(f, tau, parameters, state, time):
    """(assignments, expressions) of dx/dt at stage variables ``state`` and time ``time``."""
    n = len(f)
    names = {f"x{i + 1}": state[i] for i in range(n)}
    names["t"] = time
    names.update({p: f"p_{p}" for p in parameters})
    emitter = Emitter(names)
    for expr in list(f) + list(tau):
        emitter.count(expr.tree)
    rows = []
    for i in range(n):
        first = state[i + 1] if i < n - 1 else "aleph"
        rows.append(emitter.emit_sum(first, additive_terms(f[i].tree) + additive_terms(tau[i].tree)))
    return emitter.assignments, rows


def advance_source(f: Sequence[Expression], tau: Sequence[Expression], parameters: Sequence[str]) -> str:
    """Python source of ``_make(p_<name>, ...)`` returning ``advance(t0, x, aleph, h, substeps)``.

    :func:`pptc.plant.integrate.rk4_advance` with this right-hand side written into it: the same four
    stages on the same equal substeps, the same arithmetic in the same order (stage states
    ``x + half k1``, ``x + half k2``, ``x + hs k3``; the update ``x + hs/6 (k1 + 2 (k2 + k3) + k4)``),
    without a function call per stage. Bit-identical to the generic RK4 (tested).
    """
    n = len(f)
    xs = [f"x{i}" for i in range(1, n + 1)]
    args = ", ".join(f"p_{p}" for p in parameters)
    body = [f"def _make({args}):",
            "    def advance(t0, x, aleph, h, substeps):",
            "        hs = h / substeps",
            "        half = 0.5 * hs",
            "        sixth = hs / 6.0",
            f"        {', '.join(xs)}, = x",
            "        for j in _range(substeps):",
            "            t = t0 + j * hs"]
    stages = [("k1", xs, "t", None, None),
              ("k2", [f"a{i}" for i in range(1, n + 1)], "ta", "half", "k1"),
              ("k3", [f"b{i}" for i in range(1, n + 1)], "ta", "half", "k2"),
              ("k4", [f"c{i}" for i in range(1, n + 1)], "tb", "hs", "k3")]
    for k, state, time, step, previous in stages:
        if time == "ta" and k == "k2":
            body.append("            ta = t + half")
        if time == "tb":
            body.append("            tb = t + hs")
        if previous is not None:
            for i in range(n):
                body.append(f"            {state[i]} = {xs[i]} + {step} * {previous}_{i + 1}")
        assignments, rows = _derivatives(f, tau, parameters, state, time)
        body += [f"            {a}" for a in assignments]
        for i, row in enumerate(rows):
            body.append(f"            {k}_{i + 1} = {row}")
    for i in range(n):
        j = i + 1
        body.append(f"            {xs[i]} = {xs[i]} + sixth * (k1_{j} + 2.0 * (k2_{j} + k3_{j}) + k4_{j})")
    body.append(f"        return [{', '.join(xs)}]")
    body.append("    return advance")
    return "\n".join(body) + "\n"


def make_rhs(source: str, parameter_values: Sequence[float]) -> Callable:
    """Compile :func:`rhs_source`'s (or :func:`advance_source`'s) output and bind the parameter values.

    The namespace holds only the whitelisted functions (and ``range`` for the substep loop): no other
    built-ins.
    """
    namespace = {"__builtins__": {}, "_range": range}
    namespace.update({f"_f_{name}": fn for name, fn in _FUNCTION_OBJECTS.items()})
    exec(compile(source, "<plant description>", "exec"), namespace)  # noqa: S102 - our own printed source
    return namespace["_make"](*[float(v) for v in parameter_values])
