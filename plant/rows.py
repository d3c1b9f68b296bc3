"""The rows of eq. (1) in a plant description: ``f``, ``g`` and ``tau``, checked.

Row i of the plant is ``x_i' = f_i + g_i x_{i+1} + tau_i`` (``x_n' = f_n + g_n aleph + tau_n``).
f_i and g_i may use x1..x_i (the strict-feedback form; f_n and g_n every state) and the
parameters, g_i also ``t``; tau_i may use ``t`` and the parameters. ``g`` is optional: each g_i
defaults to ``"1"``, which gives the paper's eq. (1) and today's generated code
(:mod:`pptc.plant.codegen`). A description's g at its start (t = 0, x0, the default parameters)
must be non-zero (:func:`check_start_gains`).
"""

from __future__ import annotations

import ast

from .expressions import ExpressionError, parse_expression
from .fields import DescriptionError, states_up_to

__all__ = ["MAX_ORDER", "right_hand_sides", "expressions", "strict_feedback", "is_unit_gain", "check_start_gains"]

MAX_ORDER = 32
"""Largest plant order accepted (the controller FMUs go to n = 8)."""


def right_hand_sides(source, data) -> tuple[list, list, list]:
    """The raw ``f`` (required, 1..MAX_ORDER entries), ``tau`` (padded with "0") and ``g`` (n entries,
    default all "1")."""
    if "f" not in data:
        raise DescriptionError(source, "f", "is required (the list f_1..f_n; n = its length)")
    f_raw = data["f"]
    if not isinstance(f_raw, list) or not f_raw:
        raise DescriptionError(source, "f", "must be a non-empty array of expressions, one per state")
    n = len(f_raw)
    if n > MAX_ORDER:
        raise DescriptionError(source, "f", f"has {n} entries; at most {MAX_ORDER}")
    tau_raw = data.get("tau", ["0"] * n)
    if not isinstance(tau_raw, list) or len(tau_raw) > n:
        raise DescriptionError(source, "tau", f"must be an array of at most {n} expressions (one per state)")
    g_raw = data.get("g", ["1"] * n)
    if not isinstance(g_raw, list) or len(g_raw) != n:
        raise DescriptionError(source, "g", f"must be an array of {n} expressions, one input gain per state "
                                            f"(g_i multiplies x_(i+1), g_{n} multiplies aleph; \"1\" for none)")
    return f_raw, list(tau_raw) + ["0"] * (n - len(tau_raw)), list(g_raw)


def expressions(source, key, raw, allowed_for) -> list:
    """Each expression of ``raw`` parsed with the names ``allowed_for(i)``."""
    out = []
    for i, text in enumerate(raw):
        try:
            out.append(parse_expression(text, allowed_for(i)))
        except ExpressionError as exc:
            raise DescriptionError(source, f"{key}[{i}] ({key}_{i + 1})", str(exc)) from None
    return out


def strict_feedback(source, key: str, rows: list, states: set) -> None:
    """Row i's ``key`` (f or g) may depend on x1..x_i only (eq. 1); row n's on every state.

    The message says where a state beyond belongs: x_(i+1) enters row i only through g_i x_(i+1).
    """
    n = len(rows)
    for i, expr in enumerate(rows[:-1]):
        k = i + 1
        beyond = sorted((expr.names & states) - {f"x{j}" for j in range(1, k + 1)}, key=lambda s: int(s[1:]))
        if beyond:
            also = " and t" if key == "g" else ""
            gain = (f"; a gain on x{k + 1} goes in the key g (g_{k}, default 1)"
                    if key == "f" and f"x{k + 1}" in beyond else "")
            raise DescriptionError(source, f"{key}[{i}] ({key}_{k})",
                                   f"uses {', '.join(beyond)}: {key}_{k} may depend on {states_up_to(k)}{also} "
                                   f"(row {k} of {n} of the strict-feedback form, eq. 1: x{k}' = f_{k} + g_{k}*x{k + 1} + "
                                   f"tau_{k}){gain}")


def is_unit_gain(expr) -> bool:
    """True for a g_i written as the number 1 (``"1"``, ``1``, ``"1.0"``): the paper's eq. (1) row."""
    tree = expr.tree
    return isinstance(tree, ast.Constant) and isinstance(tree.value, (int, float)) and float(tree.value) == 1.0


def check_start_gains(source, gains, t0: float, x0) -> None:
    """Each g_i at (``t0``, ``x0``) must be a non-zero finite number (``gains(t, x) -> list``)."""
    try:
        values = gains(t0, list(x0))
    except (ArithmeticError, ValueError) as exc:    # a division by zero, a math domain error
        raise DescriptionError(source, "g", f"cannot be evaluated at t = {t0:g} with x0 and the default "
                                            f"parameters ({exc})") from None
    for i, value in enumerate(values):
        if not value == value or value == 0.0 or abs(value) == float("inf"):
            raise DescriptionError(source, f"g[{i}] (g_{i + 1})",
                                   f"is {value} at t = {t0:g} with x0 and the default parameters: every input "
                                   f"gain must be non-zero (and finite) at the start, or the plant is not "
                                   f"controllable there")
