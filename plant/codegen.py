"""The plant's generated code: the right-hand side of eq. (1) and its RK4 step as forms.

For a plant of order n the right-hand side is, in the notation of eq. (1)::

    rhs(t, x, aleph) = [g1 x2 + f1 + tau1, ..., g_{n-1} xn + f_{n-1} + tau_{n-1}, gn aleph + fn + taun]

A g_i that is the number 1 (the default) is not written at all: the row is ``x_{i+1} + f_i +
tau_i``, the code of a plant without gains, so such plants give the same bits as before gains
existed. The rows are built by :class:`pptc.plant.expressions.Emitter` from trees that
:func:`pptc.plant.expressions.parse_expression` has checked against its whitelist; the user's text
itself is never executed. Each top-level sum in f_i and tau_i is appended term by term
(``x2 - 1.5*x1 + d1*sin(t)``), which is the same arithmetic in the same order as a hand-written
line, and a function call that occurs more than once (``sin(t)`` in several tau_i) is computed once
per evaluation. Parameters are bound when the function is made (:func:`make_rhs`), so the hot path
reads only locals.

:func:`advance_form` is the whole RK4 step as a :class:`~pptc.plant.codeform.Form`; its scalar
source (:func:`advance_source`) is what the plant FMU runs, and the batch engine prints the same
form over arrays of points (:mod:`pptc.batch.arraycode`, :mod:`pptc.batch.kernel`).
"""

from __future__ import annotations

import ast
import math
from typing import Callable, Sequence

from .expressions import FUNCTIONS, Emitter, Expression, additive_terms
from .codeform import Form, Guard, Let, Loop, expr, scalar_source
from .gains import ControllabilityLoss
from .rows import is_unit_gain

__all__ = ["rhs_form", "rhs_source", "gains_form", "gains_source", "advance_form", "advance_source", "make_rhs",
           "SCALAR_FUNCTIONS"]

SCALAR_FUNCTIONS = {f"_f_{name}": (abs if name == "abs" else getattr(math, name)) for name in FUNCTIONS}
"""The whitelisted functions by their names in the printed source (``abs`` is the built-in)."""


def _gained(g, n: int) -> list:
    """The g_i trees that are not the number 1 (None where g_i is 1), n entries."""
    if g is None:
        return [None] * n
    return [None if is_unit_gain(e) else e.tree for e in g]


def _any_gain(gains) -> bool:
    """True if any g_i (of :func:`_gained`'s list) is not the number 1."""
    return any(tree is not None for tree in gains)


def _emitter(names: dict, trees) -> Emitter:
    emitter = Emitter(names)
    for tree in trees:
        if tree is not None:
            emitter.count(tree)
    return emitter


def _rows(emitter, f, tau, gains, state: Sequence[str], held=None) -> list[ast.expr]:
    """Row i: ``[g_i *] x_{i+1} + f_i + tau_i`` (``aleph`` last), term by term; ``held[i]``: a local
    already holding g_i."""
    n = len(f)
    rows = []
    for i in range(n):
        first: ast.expr = ast.Name(state[i + 1] if i < n - 1 else "aleph", ast.Load())
        if gains[i] is not None:
            factor = ast.Name(held[i], ast.Load()) if held else emitter.emit(gains[i])
            first = ast.BinOp(factor, ast.Mult(), first)
        rows.append(emitter.emit_sum(first, additive_terms(f[i].tree) + additive_terms(tau[i].tree)))
    return rows


def _parameter_constants(parameters) -> tuple:
    return tuple((f"p_{p}", "parameters") for p in parameters)


def _state_inputs(xs) -> tuple:
    return (("t", None), ("x", tuple(xs)))


def rhs_form(f: Sequence[Expression], tau: Sequence[Expression], parameters: Sequence[str],
             g: Sequence[Expression] | None = None) -> Form:
    """``rhs(t, x, aleph) -> [dx_1/dt, ..., dx_n/dt]`` as a form (constants: ``p_<name>``).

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
    rows = _rows(emitter, f, tau, gains, xs)
    return Form("rhs", _parameter_constants(parameters), _state_inputs(xs) + (("aleph", None),),
                tuple(Let(name, value) for name, value in emitter.assignments), (("dx", tuple(rows)),))


def rhs_source(f, tau, parameters, g=None) -> str:
    """The scalar source of :func:`rhs_form`."""
    return scalar_source(rhs_form(f, tau, parameters, g))


def gains_form(g: Sequence[Expression], parameters: Sequence[str]) -> Form:
    """``gains(t, x) -> [g_1, ..., g_n]`` as a form (constants: ``p_<name>``)."""
    xs = [f"x{i}" for i in range(1, len(g) + 1)]
    emitter = _emitter(_names(xs, "t", parameters), [e.tree for e in g])
    values = tuple(emitter.emit(e.tree) for e in g)
    return Form("gains", _parameter_constants(parameters), _state_inputs(xs),
                tuple(Let(name, value) for name, value in emitter.assignments), (("g", values),))


def gains_source(g, parameters) -> str:
    """The scalar source of :func:`gains_form`."""
    return scalar_source(gains_form(g, parameters))


def _names(state: Sequence[str], time: str, parameters) -> dict:
    names = {f"x{i + 1}": s for i, s in enumerate(state)}
    names["t"] = time
    names.update({p: f"p_{p}" for p in parameters})
    return names


def _stage(f, tau, gains, parameters, k: str, state, time, check: bool) -> list:
    """The statements of one RK4 stage: ``k_i = dx_i/dt`` at ``state``, ``time``; with ``check``, each
    g_i (not 1) held in ``_g<i>`` and compared with its sign at the start (:mod:`pptc.plant.gains`)."""
    emitter = _emitter(_names(state, time, parameters), [e.tree for e in list(f) + list(tau)] + gains)
    held, checks = None, []
    if check and _any_gain(gains):
        held = [None if tree is None else f"_g{i + 1}" for i, tree in enumerate(gains)]
        for i, tree in enumerate(gains):
            if tree is not None:
                checks += [Let(f"_g{i + 1}", emitter.emit(tree)),
                           Guard("ControllabilityLoss", expr(f"_g{i + 1} * _s{i + 1} <= 0.0"),
                                 (ast.Constant(i + 1), expr(f"_g{i + 1}"), expr(time), expr(f"[{', '.join(state)}]")))]
    rows = _rows(emitter, f, tau, gains, state, held)
    hoisted = [Let(name, value) for name, value in emitter.assignments]
    return hoisted + checks + [Let(f"{k}_{i + 1}", row) for i, row in enumerate(rows)]


def advance_form(f: Sequence[Expression], tau: Sequence[Expression], parameters: Sequence[str],
                 g: Sequence[Expression] | None = None) -> Form:
    """``advance(t0, x, aleph, h, substeps) -> [x_1, ..., x_n]`` as a form: one communication step.

    :func:`pptc.plant.integrate.rk4_advance` with the right-hand side written into it: the same four
    stages on the same equal substeps, the same arithmetic in the same order (stage states
    ``x + half k1``, ``x + half k2``, ``x + hs k3``; the update ``x + hs/6 (k1 + 2 (k2 + k3) + k4)``),
    without a function call per stage. Bit-identical to the generic RK4 (tested). With input gains
    (a g_i other than 1), the constants ``_s1..._sn`` (group ``signs``) are the signs of the gains at
    the start, and each substep checks the gains first (:mod:`pptc.plant.gains`).
    """
    n = len(f)
    gains = _gained(g, n)
    xs = [f"x{i}" for i in range(1, n + 1)]
    constants = _parameter_constants(parameters)
    if _any_gain(gains):
        constants += tuple((f"_s{i}", "signs") for i in range(1, n + 1))
    body = [Let("t", expr("t0 + j * hs"))]
    stages = [("k1", xs, "t", None, None),
              ("k2", [f"a{i}" for i in range(1, n + 1)], "ta", "half", "k1"),
              ("k3", [f"b{i}" for i in range(1, n + 1)], "ta", "half", "k2"),
              ("k4", [f"c{i}" for i in range(1, n + 1)], "tb", "hs", "k3")]
    for k, state, time, step, previous in stages:
        if k == "k2":
            body.append(Let("ta", expr("t + half")))
        if k == "k4":
            body.append(Let("tb", expr("t + hs")))
        if previous is not None:
            body += [Let(state[i], expr(f"{xs[i]} + {step} * {previous}_{i + 1}")) for i in range(n)]
        body += _stage(f, tau, gains, parameters, k, state, time, k == "k1")
    for i in range(1, n + 1):
        body.append(Let(f"x{i}", expr(f"x{i} + sixth * (k1_{i} + 2.0 * (k2_{i} + k3_{i}) + k4_{i})")))
    statements = (Let("hs", expr("h / substeps")), Let("half", expr("0.5 * hs")), Let("sixth", expr("hs / 6.0")),
                  Loop("j", "substeps", tuple(body)))
    inputs = (("t0", None), ("x", tuple(xs)), ("aleph", None), ("h", None), ("substeps", None))
    return Form("advance", constants, inputs, statements, (("x", tuple(expr(x) for x in xs)),))


def advance_source(f, tau, parameters, g=None) -> str:
    """The scalar source of :func:`advance_form` (what the plant FMU compiles)."""
    return scalar_source(advance_form(f, tau, parameters, g))


def make_rhs(source: str, parameter_values: Sequence[float]) -> Callable:
    """Compile :func:`rhs_source`'s (or :func:`advance_source`'s, :func:`gains_source`'s) output and bind
    the parameter values (and, for an advance with gains, the gains' signs after them).

    The namespace holds only the whitelisted functions (and ``range`` for the substep loop, and the
    controllability report of :mod:`pptc.plant.gains`): no other built-ins.
    """
    namespace: dict = {"__builtins__": {}, "_range": range, "_ControllabilityLoss": ControllabilityLoss,
                       **SCALAR_FUNCTIONS}
    exec(compile(source, "<plant description>", "exec"), namespace)  # noqa: S102 - our own printed source
    return namespace["_make"](*[float(v) for v in parameter_values])
