"""Compile the right-hand side of eq. (1) from checked plant-description expressions.

For a plant of order n the generated function is, in the notation of eq. (1)::

    rhs(t, x, aleph) = [x2 + f1 + tau1, ..., xn + f_{n-1} + tau_{n-1}, aleph + fn + taun]

The source is printed by :class:`plant.expressions.Emitter` from trees that
:func:`plant.expressions.parse_expression` has checked against its whitelist;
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

__all__ = ["rhs_source", "make_rhs"]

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


def make_rhs(source: str, parameter_values: Sequence[float]) -> Callable:
    """Compile :func:`rhs_source`'s output and bind the parameter values.

    The namespace holds only the whitelisted functions: no built-ins.
    """
    namespace = {"__builtins__": {}}
    namespace.update({f"_f_{name}": fn for name, fn in _FUNCTION_OBJECTS.items()})
    exec(compile(source, "<plant description>", "exec"), namespace)  # noqa: S102 - our own printed source
    return namespace["_make"](*[float(v) for v in parameter_values])
