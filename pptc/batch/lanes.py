"""Code over the lanes of a block of points: statements per lane cut into loops that vectorise.

A block of points runs in lockstep: every value a point has is a *row* of one flat array ``W``
(row r of lane i is ``W[r * BP + i]``, ``BP`` the block's padded width, a constant of the printed
code, so two rows never alias and the compiler may vectorise a loop over the lanes without run-time
checks). A program is a list of items:

- :class:`Lane`: ``target = tree`` for every lane (a form's tree, or the kernel's own in the same
  expression subset, printed by :func:`pptc.plant.codeform.print_expr`);
- :class:`Scalar`: lines of the block (the step's time, a counter), the same for every lane;
- :class:`Fill`: a row set to one value for every lane when a condition of the block holds (a value
  of the time alone), computed per lane otherwise;
- :class:`Repeat`: a loop of the block around items (the RK4 substeps).

:func:`lane_code` cuts consecutive :class:`Lane` statements into loops over the lanes: a statement
that calls an elementary function (libm's, not vectorisable) sits in a loop of its own with the calls
next to it, the arithmetic between them in loops that vectorise. A name is a row when it is kept
(``kept``: the state, the constants), when it is read before it is set in a loop, or when two loops
use it; otherwise it is a local of its loop. A loop loads its rows at its start into locals of its
own names (``name__<loop>``) and stores the rows it sets at its end. The statements are the same operations on the same values as the scalar code's,
so the lanes give the scalar code's bits.
"""

from __future__ import annotations

import ast
import copy
import itertools
from dataclasses import dataclass, field

from ..plant.codeform import free_names, print_expr

__all__ = ["Lane", "Scalar", "Fill", "Repeat", "lane_code", "Layout", "VECTOR_CALLS"]

VECTOR_CALLS = frozenset({"abs", "sqrt", "copysign"})
"""Functions the compiler vectorises exactly (``fabs``, ``sqrt``, ``copysign``): not a call of libm."""


def _call(name: str) -> str:
    return "abs" if name == "abs" else f"math.{name}"


def calls(tree) -> bool:
    """True if ``tree`` calls a function that is not one of :data:`VECTOR_CALLS`."""
    return any(isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id not in VECTOR_CALLS
               for n in ast.walk(tree))


@dataclass
class Lane:
    """``target = tree`` in every lane; ``store``: the target is printed as given (a write into
    another array, such as the RMS ring), never a row."""

    target: str
    tree: ast.expr
    store: bool = False


@dataclass
class Scalar:
    """Lines of the block (not per lane)."""

    lines: list


@dataclass
class Fill:
    """Row ``target``: the scalar ``value`` of the first ``choices`` (condition, value) that holds, for
    every lane; else ``tree`` per lane."""

    target: str
    choices: list
    tree: ast.expr


@dataclass
class Repeat:
    """``for var in range(count):`` around ``items`` (in the block)."""

    var: str
    count: str
    items: list


@dataclass
class _Loop:
    statements: list
    calls: bool


@dataclass
class Layout:
    """Where each row is: ``offset(name)`` is its first element in ``W``."""

    width: int
    rows: dict = field(default_factory=dict)

    def offset(self, name: str) -> int:
        return self.rows[name] * self.width

    def add(self, name: str) -> None:
        self.rows.setdefault(name, len(self.rows))


def _units(items) -> list:
    """The items with consecutive :class:`Lane` statements grouped into loops."""
    out: list = []
    for item in items:
        if isinstance(item, Lane):
            heavy = calls(item.tree)
            last = out[-1] if out and isinstance(out[-1], _Loop) else None
            if last is not None and last.calls == heavy and not (heavy and _reads_set(last, item)):
                last.statements.append(item)
            else:
                out.append(_Loop([item], heavy))
        elif isinstance(item, Repeat):
            out.append(Repeat(item.var, item.count, _units(item.items)))
        else:
            out.append(item)
    return out


def _reads_set(loop: _Loop, item: Lane) -> bool:
    """``item`` reads a name its loop of calls sets (then the calls are not side by side)."""
    return bool(free_names(item.tree) & {s.target for s in loop.statements})


def _walk(units):
    for unit in units:
        if isinstance(unit, Repeat):
            yield from _walk(unit.items)
        else:
            yield unit


def _uses(unit) -> tuple[list, set]:
    """(names read before they are set, in order; names set) of a loop or a fill."""
    if isinstance(unit, Fill):
        return sorted(free_names(unit.tree)), {unit.target}
    early, set_ = [], set()
    for s in unit.statements:
        for name in sorted(free_names(s.tree)):
            if name not in set_ and name not in early:
                early.append(name)
        if not s.store:
            set_.add(s.target)
    return early, set_


def lane_code(items, layout: Layout, kept, lanes: set) -> list[str]:
    """The block code of ``items``: loops over lanes ``i < na`` reading and writing ``W``'s rows.

    ``kept``: the names that are rows whatever their use; ``lanes``: every name that has a value per
    lane (the others are the block's scalars). Adds the rows to ``layout``."""
    units = _units(items)
    seen: dict = {}
    for unit in _walk(units):
        if isinstance(unit, (_Loop, Fill)):
            early, set_ = _uses(unit)
            for name in set(early) | set_:
                seen.setdefault(name, set()).add(id(unit))
            for name in early:
                if name in lanes:
                    layout.add(name)
    for name in kept:
        layout.add(name)
    for name, where in seen.items():
        if name in lanes and len(where) > 1:
            layout.add(name)
    return _print(units, layout, lanes, "", itertools.count())


def _print(units, layout: Layout, lanes: set, indent: str, tags) -> list[str]:
    lines: list[str] = []
    for unit in units:
        if isinstance(unit, Scalar):
            lines += [indent + line for line in unit.lines]
        elif isinstance(unit, Repeat):
            lines.append(f"{indent}for {unit.var} in range({unit.count}):")
            lines += _print(unit.items, layout, lanes, indent + "    ", tags)
        elif isinstance(unit, Fill):
            lines += _fill(unit, layout, lanes, indent, tags)
        else:
            lines += _loop(unit, layout, lanes, indent, tags)
    return lines


class _Local(ast.NodeTransformer):
    """A copy of a tree with the loop's lane names as its locals (``name__<tag>``)."""

    def __init__(self, local) -> None:
        self.local = local

    def visit_Name(self, node):
        return ast.Name(id=self.local(node.id), ctx=ast.Load())

    def visit_Call(self, node):
        return ast.Call(func=node.func, args=[self.visit(a) for a in node.args], keywords=[])


def _loop(loop: _Loop, layout: Layout, lanes: set, indent: str, tags) -> list[str]:
    """``for i in range(na):`` with its rows loaded, its statements, its rows stored. Its lane values
    are locals of their own names (one name, one loop: less work for the compiler's type inference)."""
    early, set_ = _uses(loop)
    tag = next(tags)
    mine = (set(early) & lanes) | set_

    def local(name: str) -> str:
        return f"{name}__{tag}" if name in mine else name

    def text(tree) -> str:
        return print_expr(_Local(local).visit(copy.deepcopy(tree)), call=_call)

    inner = indent + "    "
    lines = [f"{indent}for i in range(na):"]
    lines += [f"{inner}{local(name)} = W[{layout.offset(name)} + i]" for name in early if name in lanes]
    lines += [f"{inner}{s.target if s.store else local(s.target)} = {text(s.tree)}" for s in loop.statements]
    lines += [f"{inner}W[{layout.offset(name)} + i] = {local(name)}" for name in sorted(set_) if name in layout.rows]
    return lines


def _fill(fill: Fill, layout: Layout, lanes: set, indent: str, tags) -> list[str]:
    offset, lines = layout.offset(fill.target), []
    for j, (condition, value) in enumerate(fill.choices):
        lines += [f"{indent}{'if' if j == 0 else 'elif'} {condition}:", f"{indent}    fill = {value}",
                  f"{indent}    for i in range(na):", f"{indent}        W[{offset} + i] = fill"]
    body = _loop(_Loop([Lane(fill.target, fill.tree)], calls(fill.tree)), layout, lanes, indent + "    ", tags)
    return lines + [f"{indent}else:"] + body
