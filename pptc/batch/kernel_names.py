"""The law's and the plant's forms inside one kernel: their names, and what depends on the time alone.

The block kernel (:mod:`pptc.batch.block_source`) inlines two forms (:mod:`pptc.plant.codeform`):
the law of :func:`pptc.controller.lawgen.law_form` and the description's RK4 step. Their names
would meet (both have an ``x1``, a ``t``), so every name of a form is prefixed (:class:`Side`:
``l_`` for the law's, ``q_`` for the plant's), except the inputs the kernel gives: the law's states
are the plant's, its time is the controller's clock, the step's start time, step and substeps
are the kernel's own, and its aleph the held one.

What depends on the time alone is computed once per chunk for every step, by :func:`prepare_lines`
from the same expressions, so the same values: the law's statements of its ``time`` constants
(the funnel, the internal reference: :func:`law_time_lets`), read by the lanes when every lane
has the first point's, and the plant's calls of the time in each substep (:func:`step_time_lets`).
"""

from __future__ import annotations

import ast
import copy

from ..plant.codeform import free_names, has_call, print_expr

__all__ = ["Side", "sides", "flat", "inputs_of", "weights", "law_time_lets", "step_time_lets", "time_calls",
           "prepare_lines", "CODES", "LIMIT_COLUMNS"]

CODES = {0: ("ok", None), 1: ("bound_violated", "violated"), 2: ("error", "invalid"), 3: ("error", "plant"),
         4: ("stopped", "linked")}
"""A point's end code in ``CODE[p]`` -> (status, the kind of its message, :func:`pptc.batch.ends.end_message`)."""

LIMIT_COLUMNS = ("v_min", "v_max", "v_rate_max")
"""The columns of the limits' array (a description's limits that are absent are never read)."""

STEP_INPUTS = ("t0", "h", "substeps")
"""The RK4 step's inputs that are the same for every point."""


def _call(name: str) -> str:
    return "abs" if name == "abs" else "float" if name == "float" else f"math.{name}"


class _Renamed(ast.NodeTransformer):
    """A copy of a tree with every name read renamed (the functions called keep theirs)."""

    def __init__(self, side: "Side") -> None:
        self.side = side

    def visit_Name(self, node):
        return ast.Name(id=self.side.name(node.id), ctx=ast.Load())

    def visit_Call(self, node):
        return ast.Call(func=node.func, args=[self.visit(a) for a in node.args], keywords=[])


class Side:
    """One form's names in the kernel: ``prefix + name``, or what ``mapping`` says."""

    def __init__(self, prefix: str, mapping: dict) -> None:
        self.prefix, self.mapping = prefix, mapping

    def name(self, name: str) -> str:
        return self.mapping.get(name, self.prefix + name)

    def target(self, target) -> str:
        if isinstance(target, str):
            return self.name(target)
        raise ValueError("a tuple target (an RBF basis) is not in the compiled kernel")

    def tree(self, tree) -> ast.expr:
        """``tree`` with this side's names."""
        return _Renamed(self).visit(copy.deepcopy(tree))

    def expr(self, tree) -> str:
        """``tree`` with this side's names, printed (``math.f`` for a function f)."""
        return print_expr(self.tree(tree), call=_call)


def flat(names) -> list:
    """The names of a (nested) sequence input or output, in column order."""
    if isinstance(names, tuple):
        return [leaf for item in names for leaf in flat(item)]
    return [names]


def inputs_of(form, argument: str):
    """The names of ``form``'s input ``argument``."""
    return dict(form.inputs)[argument]


def weights(law) -> list[list[str]]:
    """The weight names of each network (the law's ``thetas`` input)."""
    return [list(names) for names in inputs_of(law, "thetas")]


def sides(law, step) -> tuple[Side, Side]:
    """The law's and the plant's names (module docstring)."""
    plant = Side("q_", {"t0": "t", "h": "h", "substeps": "substeps", "aleph": "aleph"})
    mapping = {"t": "clock"} | {x: plant.name(px) for x, px in zip(flat(inputs_of(law, "x")),
                                                                   flat(inputs_of(step, "x")))}
    return Side("l_", mapping), plant


def law_time_lets(law) -> list:
    """The law's top-level statements of its ``time`` constants and t alone, in order (a given y_r,
    a default, is one of them, but what follows from it is not)."""
    known = {name for name, group in law.constants if group == "time"} | {"t"}
    out = []
    for s in law.statements:
        if s.kind == "let" and isinstance(s.target, str) and free_names(s.value) <= known:
            out.append(s)
            if not s.default:
                known.add(s.target)
    return out


def _targets(target) -> list[str]:
    return [target] if isinstance(target, str) else list(target)


def step_time_lets(step) -> tuple[list, list]:
    """(top-level, loop) statements of the RK4 step of :data:`STEP_INPUTS` alone (through the loop
    variable): the same for every point."""
    known = set(STEP_INPUTS)
    top, inner = [], []
    for s in step.statements:
        if s.kind == "let" and free_names(s.value) <= known:
            top.append(s)
            known.update(_targets(s.target))
        elif s.kind == "loop":
            known.add(s.var)
            for b in s.body:
                if b.kind == "let" and free_names(b.value) <= known:
                    inner.append(b)
                    known.update(_targets(b.target))
                elif b.kind == "let":    # a name written from a point's values is no longer the time's
                    known.difference_update(_targets(b.target))
    return top, inner


def time_calls(step) -> list:
    """The loop statements of :func:`step_time_lets` that call a function: ``TT[k, j, q]``."""
    return [s for s in step_time_lets(step)[1] if has_call(s.value)]


def prepare_lines(law, step) -> list[str]:
    """What depends on the time alone, for every step: the law's :func:`law_time_lets` at the
    controller's clock from the first point's constants (``C[0, j]``) into ``SH[k, q]``, the plant's
    :func:`time_calls` in each substep into ``TT[k, j, q]`` (lines of the block kernel)."""
    lside, pside = sides(law, step)
    lines = [f"{lside.name(name)} = C[0, {i}]" for i, (name, group) in enumerate(law.constants) if group == "time"]
    lines += ["for k in range(steps + 1):", "    clock = t0 if k == 0 else (t0 + (k - 1) * h) + h"]
    for q, s in enumerate(law_time_lets(law)):
        lines += [f"    {lside.target(s.target)} = {lside.expr(s.value)}", f"    SH[k, {q}] = {lside.target(s.target)}"]
    top, inner = step_time_lets(step)
    loop = next(s for s in step.statements if s.kind == "loop")
    lines += ["for k in range(steps):", "    t = t0 + k * h"]
    lines += [f"    {pside.target(s.target)} = {pside.expr(s.value)}" for s in top]
    lines.append(f"    for {pside.name(loop.var)} in range(substeps):")
    q = 0
    for s in inner:
        lines.append(f"        {pside.target(s.target)} = {pside.expr(s.value)}")
        if has_call(s.value):
            lines.append(f"        TT[k, {pside.name(loop.var)}, {q}] = {pside.target(s.target)}")
            q += 1
    return lines
