"""A generated function as data: named constants, inputs, statements and outputs, printed per target.

The plant's RK4 step (:mod:`pptc.plant.codegen`) and the controller's law
(:mod:`pptc.controller.lawgen`) are each built once as a :class:`Form`; printers turn a form into
source for one target: :func:`scalar_source` here (what the FMUs and the in-process models
run), and outside the model packages the numpy array path and the compiled kernels over points
(:mod:`pptc.batch.arraycode`, :mod:`pptc.batch.kernel`). A printer reads the form's structure
(which names are inputs, constants or outputs, which statement is a check: each statement says what
it is in ``kind``, since the plant's and the controller's copies of this module have classes of
their own) and never the text another printer made, so a change to a law is one change to its form.

Expressions are :mod:`ast` trees of a small subset: float constants, names, ``+ - * / **``, unary
``-``, calls of a named function with positional arguments, one comparison, conditional
expressions and lists. :func:`print_expr` prints them with the parentheses their structure needs
and no others, so a printed expression is evaluated in exactly the tree's order: the same
operations on the same values in every target, which is what makes the targets agree to the bit.

This module is the same file in the plant and controller packages (each FMU ships its own
package only).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from typing import ClassVar

__all__ = ["Let", "Guard", "Loop", "Form", "expr", "free_names", "has_call", "print_expr", "scalar_source",
           "function_source", "value_source", "target_source", "SCALAR_PREFIX"]

SCALAR_PREFIX = "_f_"
"""A function ``f`` of an expression is ``_f_f`` in the namespace of the scalar and array targets."""

_BINOPS = {ast.Add: ("+", 10), ast.Sub: ("-", 10), ast.Mult: ("*", 11), ast.Div: ("/", 11), ast.Pow: ("**", 13)}
_COMPARE = {ast.GtE: ">=", ast.Gt: ">", ast.LtE: "<=", ast.Lt: "<", ast.Eq: "==", ast.NotEq: "!="}
_ATOM, _UNARY, _COMPARISON, _CONDITIONAL = 14, 12, 5, 1


def expr(text: str) -> ast.expr:
    """The tree of one expression of the generated code (written by the form builders, not by users).

    >>> print_expr(expr("-(k0 * zeta1 + dot) / ybar"))
    '-(k0 * zeta1 + dot) / ybar'
    """
    tree = ast.parse(text, mode="eval").body
    for node in ast.walk(tree):
        if not isinstance(node, (ast.expr, ast.operator, ast.unaryop, ast.cmpop, ast.expr_context)):
            raise ValueError(f"not an expression of a form: {text!r}")
    return tree


def free_names(tree: ast.expr) -> set[str]:
    """The names an expression reads (not the functions it calls)."""
    called = {id(node.func) for node in ast.walk(tree) if isinstance(node, ast.Call)}
    return {node.id for node in ast.walk(tree) if isinstance(node, ast.Name) and id(node) not in called}


def has_call(tree: ast.expr) -> bool:
    """True if the expression calls a function."""
    return any(isinstance(node, ast.Call) for node in ast.walk(tree))


@dataclass(frozen=True)
class Let:
    """``target = value`` (a tuple of names: the value is a sequence, unpacked). With ``default``, ``target`` is also an optional input of the function: the
    value is computed only where the caller gave none."""

    target: str | tuple
    value: ast.expr
    default: bool = False
    kind: ClassVar[str] = "let"


@dataclass(frozen=True)
class Guard:
    """A check: where ``condition`` holds the evaluation has failed with ``check`` (the scalar target
    raises ``_<check>(*report)``; the batch targets mark the point and go on)."""

    check: str
    condition: ast.expr
    report: tuple = ()
    kind: ClassVar[str] = "guard"


@dataclass(frozen=True)
class Loop:
    """``for var in range(count): body`` (``count`` an input)."""

    var: str
    count: str
    body: tuple
    kind: ClassVar[str] = "loop"


@dataclass(frozen=True)
class Form:
    """One generated function.

    Attributes
    ----------
    name : str
        The function's name.
    constants : tuple of (name, group)
        What ``_make`` binds, in its argument order; the group names where a batch target keeps it.
    inputs : tuple of (argument, names)
        The function's arguments in order; ``names`` is None for a plain value, a tuple of names for
        a sequence unpacked, or a tuple of tuples for a sequence of sequences.
    statements : tuple
        :class:`Let`, :class:`Guard` and :class:`Loop` statements, in order.
    outputs : tuple of (name, value)
        What the function gives: ``value`` a tree, or a tuple (of tuples) of trees for a list (of lists).
    result : str or None
        The scalar target returns ``result(*outputs)``; None: the single output itself.
    """

    name: str
    constants: tuple
    inputs: tuple
    statements: tuple
    outputs: tuple
    result: str | None = None

    def output(self, name: str):
        """The value of output ``name``."""
        return dict(self.outputs)[name]

    def defaults(self) -> list[str]:
        """The optional inputs (targets of a default :class:`Let`)."""
        return [s.target for s in self.statements if s.kind == "let" and s.default]


def _prec(node) -> int:
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)][1]
    if isinstance(node, ast.UnaryOp):
        return _UNARY
    if isinstance(node, ast.Compare):
        return _COMPARISON
    if isinstance(node, ast.IfExp):
        return _CONDITIONAL
    return _ATOM


def print_expr(node, call=lambda name: SCALAR_PREFIX + name, conditional=None) -> str:
    """Python source of a form's expression: ``call(name)`` is printed for a function's name, and
    ``conditional(test, body, orelse)`` (printed parts) for a conditional expression when given.

    >>> print_expr(expr("(-x) ** 2 + 2 ** -x - (a - b)"))
    '(-x) ** 2 + 2 ** -x - (a - b)'
    >>> print_expr(expr("a / (b * c) if e >= 0.0 else sin(t)"), call=lambda f: "math." + f)
    'a / (b * c) if e >= 0.0 else math.sin(t)'
    """
    def text(child, parens: bool) -> str:
        out = print_expr(child, call, conditional)
        return f"({out})" if parens else out

    if isinstance(node, ast.Constant):
        return repr(node.value)
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.BinOp):
        symbol, prec = _BINOPS[type(node.op)]
        lp, rp = _prec(node.left), _prec(node.right)
        if prec == _BINOPS[ast.Pow][1]:   # right-associative; binds tighter than a unary minus on its left
            return f"{text(node.left, lp <= prec)} {symbol} {text(node.right, rp < _UNARY)}"
        return f"{text(node.left, lp < prec)} {symbol} {text(node.right, rp <= prec)}"
    if isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, ast.USub):
            raise ValueError(f"unary {type(node.op).__name__} is not in a form")
        return f"-{text(node.operand, _prec(node.operand) < _UNARY)}"
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        return f"{call(node.func.id)}({', '.join(text(a, False) for a in node.args)})"
    if isinstance(node, ast.Compare):
        (op,), (right,) = node.ops, node.comparators
        return f"{text(node.left, _prec(node.left) <= _COMPARISON)} {_COMPARE[type(op)]} " \
               f"{text(right, _prec(right) <= _COMPARISON)}"
    if isinstance(node, ast.IfExp):
        parts = [text(n, _prec(n) <= _CONDITIONAL) for n in (node.test, node.body, node.orelse)]
        return conditional(*parts) if conditional else f"{parts[1]} if {parts[0]} else {parts[2]}"
    if isinstance(node, (ast.List, ast.Tuple)):
        return "[" + ", ".join(text(e, False) for e in node.elts) + "]"
    raise ValueError(f"{type(node).__name__} is not in a form")


def value_source(value, printer) -> str:
    """An output's value printed: a tree, or a (nested) list of trees."""
    if isinstance(value, tuple):
        return "[" + ", ".join(value_source(v, printer) for v in value) + "]"
    return printer(value)


def target_source(target) -> str:
    """A :class:`Let`'s target printed: a name, or ``a, b,`` for a tuple of names."""
    return target if isinstance(target, str) else f"{', '.join(target)},"


def unpack_lines(argument: str, names) -> list[str]:
    """``a, b, = argument`` for a sequence input (and each inner sequence of a nested one)."""
    if names is None:
        return []
    if names and isinstance(names[0], tuple):
        groups = [f"{argument}_{i}" for i in range(len(names))]
        lines = [f"{', '.join(groups)}, = {argument}"]
        for group, inner in zip(groups, names):
            lines += unpack_lines(group, inner)
        return lines
    return [f"{', '.join(names)}, = {argument}"]


def scalar_source(form: Form) -> str:
    """Python source of ``_make(<constants>) -> <name>(<inputs>)`` for one point: the FMUs' code.

    The namespace it is compiled in provides ``_f_<function>`` for every function called,
    ``_range``, ``_<check>`` (an exception) for every guard's check and the ``result`` constructor.
    """
    return function_source(form)


def _raise(guard: Guard, indent: str) -> list[str]:
    report = ", ".join(print_expr(r) for r in guard.report)
    return [f"{indent}if {print_expr(guard.condition)}:", f"{indent}    raise _{guard.check}({report})"]


def function_source(form: Form, conditional=None, guard=_raise, before=(), returned: str = "{}") -> str:
    """``_make(<constants>) -> <name>(<inputs>)`` with a target's choices: how a conditional
    expression is printed (:func:`print_expr`), the lines a :class:`Guard` becomes
    (``guard(statement, indent)``), lines at the start of the function, and the returned
    expression (``returned.format(result)``)."""
    optional = form.defaults()
    arguments = [name for name, _ in form.inputs] + [f"{name}=None" for name in optional]
    lines = [f"def _make({', '.join(name for name, _ in form.constants)}):",
             f"    def {form.name}({', '.join(arguments)}):"]
    for name, names in form.inputs:
        lines += [f"        {line}" for line in unpack_lines(name, names)]
    lines += [f"        {line}" for line in before]

    bound = {name for name, _ in form.constants}

    def call(name: str) -> str:        # a constant that is a function (an RBF basis) is called by its name
        return name if name in bound else SCALAR_PREFIX + name

    def printer(node) -> str:
        return print_expr(node, call=call, conditional=conditional)

    lines += _block(form.statements, "        ", printer, guard)
    outputs = [value_source(value, printer) for _, value in form.outputs]
    result = f"{form.result}({', '.join(outputs)})" if form.result else outputs[0]
    lines.append(f"        return {returned.format(result)}")
    lines.append(f"    return {form.name}")
    return "\n".join(lines) + "\n"


def _block(statements, indent: str, printer, guard) -> list[str]:
    lines = []
    for s in statements:
        if s.kind == "let" and s.default:
            lines += [f"{indent}if {s.target} is None:", f"{indent}    {s.target} = {printer(s.value)}"]
        elif s.kind == "let":
            lines.append(f"{indent}{target_source(s.target)} = {printer(s.value)}")
        elif s.kind == "guard":
            lines += guard(s, indent)
        else:
            lines.append(f"{indent}for {s.var} in _range({s.count}):")
            lines += _block(s.body, indent + "    ", printer, guard)
    return lines
