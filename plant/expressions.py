"""Arithmetic expressions of a plant description: a whitelist parser and a code generator.

A plant description gives f_i and tau_i as strings such as ``"0.1*sin(x2) - a*x3"``.
They are parsed with :mod:`ast` and checked node by node against a whitelist:

- numbers (finite), ``+ - * / **``, unary ``-`` and ``+``, parentheses;
- the names the caller allows (state variables, ``t``, named parameters) and ``pi``;
- calls of the functions in :data:`FUNCTIONS`, each with exactly one positional argument.

Everything else - attribute access, subscripts, other calls (``__import__``, ``eval``),
lambdas, comprehensions, comparisons, keyword arguments, strings - is refused with a
:class:`ExpressionError` that names the construct. Nothing the user wrote is ever
evaluated as Python: :func:`emit` prints Python source from the *checked* tree with its
own printer (every literal re-printed as ``repr(float)``, every name mapped to a local
of the generated function), and only that source is compiled (:mod:`pptc.plant.codegen`).
"""

from __future__ import annotations

import ast
import math
from dataclasses import dataclass

from .codeform import print_expr

__all__ = ["FUNCTIONS", "ExpressionError", "Expression", "parse_expression", "closest"]

FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "abs", "tanh", "sinh", "cosh", "atan")
"""Functions an expression may call (``math`` semantics; ``abs`` is the built-in)."""

CONSTANTS = {"pi": math.pi}
"""Named constants an expression may use."""

MAX_LENGTH = 10_000
"""Longest expression accepted, in characters (deeper trees than Python's parser takes are refused too)."""

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_REFUSED_BINOPS = {ast.BitXor: "'^' (use '**' for powers)", ast.FloorDiv: "'//'", ast.Mod: "'%'",
                   ast.MatMult: "'@'", ast.LShift: "'<<'", ast.RShift: "'>>'", ast.BitOr: "'|'",
                   ast.BitAnd: "'&'"}
_NODE_NAMES = {
    ast.Attribute: "attribute access", ast.Subscript: "subscripts", ast.Lambda: "lambda",
    ast.ListComp: "comprehensions", ast.SetComp: "comprehensions", ast.DictComp: "comprehensions",
    ast.GeneratorExp: "comprehensions", ast.Compare: "comparisons", ast.BoolOp: "'and'/'or'",
    ast.IfExp: "conditional expressions", ast.List: "lists", ast.Tuple: "tuples", ast.Dict: "dicts",
    ast.Set: "sets", ast.Starred: "'*' unpacking", ast.NamedExpr: "':='", ast.JoinedStr: "strings",
    ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield", ast.Slice: "slices",
}


class ExpressionError(ValueError):
    """An expression outside the whitelist; the message names the construct (and the closest valid name)."""


def closest(name: str, choices) -> str | None:
    """The valid name closest to ``name`` (difflib), or None."""
    import difflib

    found = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.5)
    return found[0] if found else None


@dataclass(frozen=True)
class Expression:
    """A checked expression: its text, its tree and the names it uses."""

    text: str
    tree: ast.expr
    names: frozenset


def parse_expression(text, allowed_names) -> Expression:
    """Parse and check one expression.

    Parameters
    ----------
    text : str
        The expression as written.
    allowed_names : iterable of str
        Variable and parameter names it may use (``pi`` and :data:`FUNCTIONS` always).

    Raises
    ------
    ExpressionError
    """
    if isinstance(text, bool) or not isinstance(text, (str, int, float)):
        raise ExpressionError(f"must be a string expression or a number, got {type(text).__name__}")
    text = str(text)
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"is {len(text)} characters long; at most {MAX_LENGTH}")
    if not text.strip():
        raise ExpressionError("is empty")
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError as exc:
        raise ExpressionError(f"is not a valid expression ({exc.msg}, column {exc.offset})") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError("is nested too deeply or is not a valid expression") from None
    allowed = frozenset(allowed_names)
    names: set[str] = set()
    try:
        _check(tree, allowed, names)
    except RecursionError:
        raise ExpressionError("is nested too deeply") from None
    return Expression(text, tree, frozenset(names))


def _check(node, allowed, names) -> None:
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"constant {value!r} is not a number")
        try:
            number = float(value)
        except OverflowError:
            raise ExpressionError(f"number {str(value)[:20]}... is too large") from None
        if not math.isfinite(number):
            raise ExpressionError(f"number {value!r} is not finite")
        return
    if isinstance(node, ast.Name):
        if node.id in allowed or node.id in CONSTANTS:
            names.add(node.id)
            return
        if node.id in FUNCTIONS:
            raise ExpressionError(f"function {node.id!r} is used without calling it")
        near = closest(node.id, sorted(allowed) + list(CONSTANTS))
        raise ExpressionError(f"unknown name {node.id!r}" + (f"; did you mean {near!r}?" if near else "")
                              + f" (allowed here: {', '.join(sorted(allowed) + list(CONSTANTS))})")
    if isinstance(node, ast.BinOp):
        if type(node.op) not in _BINOPS:
            raise ExpressionError(f"operator {_REFUSED_BINOPS.get(type(node.op), type(node.op).__name__)} "
                                  f"is not allowed; allowed: + - * / **")
        _check(node.left, allowed, names)
        _check(node.right, allowed, names)
        return
    if isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd)):
            raise ExpressionError(f"unary operator {type(node.op).__name__} is not allowed; allowed: - +")
        _check(node.operand, allowed, names)
        return
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name):
            raise ExpressionError("only calls of the named functions are allowed "
                                  f"({', '.join(FUNCTIONS)}), not of {_describe(node.func)}")
        fname = node.func.id
        if fname not in FUNCTIONS:
            near = closest(fname, FUNCTIONS)
            raise ExpressionError(f"unknown function {fname!r}" + (f"; did you mean {near!r}?" if near else "")
                                  + f" (allowed: {', '.join(FUNCTIONS)})")
        if node.keywords or len(node.args) != 1 or isinstance(node.args[0], ast.Starred):
            raise ExpressionError(f"function {fname!r} takes exactly one positional argument")
        _check(node.args[0], allowed, names)
        return
    raise ExpressionError(f"{_describe(node)} are not allowed" if _describe(node).endswith("s")
                          else f"{_describe(node)} is not allowed")


def _describe(node) -> str:
    for cls, label in _NODE_NAMES.items():
        if isinstance(node, cls):
            return label
    return type(node).__name__


# -- code generation -------------------------------------------------------------------------
def additive_terms(tree: ast.expr) -> list[tuple[str, ast.expr]]:
    """Flatten a left-associated chain of ``+``/``-`` into ``[(sign, term), ...]``.

    ``a - b + c`` gives ``[("+", a), ("-", b), ("+", c)]`` and ``-b`` gives
    ``[("-", b)]``; literal zeros are dropped. Appending the terms to another
    expression with these signs is mathematically the same as adding the whole
    chain (``+`` and ``-`` are the lowest-precedence operators allowed).
    """
    if isinstance(tree, ast.BinOp) and isinstance(tree.op, (ast.Add, ast.Sub)):
        right = additive_terms(tree.right)
        if isinstance(tree.op, ast.Sub):
            right = [("-" if s == "+" else "+", t) for s, t in right] if len(right) == 1 else [("-", tree.right)]
        elif len(right) != 1:
            right = [("+", tree.right)]
        return additive_terms(tree.left) + right
    if isinstance(tree, ast.UnaryOp) and isinstance(tree.op, ast.USub):
        inner = additive_terms(tree.operand)
        if len(inner) == 1:
            return [("-" if inner[0][0] == "+" else "+", inner[0][1])]
        return [("-", tree.operand)]
    if isinstance(tree, ast.UnaryOp) and isinstance(tree.op, ast.UAdd):
        return additive_terms(tree.operand)
    if isinstance(tree, ast.Constant) and tree.value == 0:
        return []
    return [("+", tree)]


class Emitter:
    """Turns checked trees into the trees of generated code (:mod:`pptc.plant.codeform`): each name
    mapped to the local it becomes, every literal a float, unary plus dropped, and a function call
    that occurs more than once computed once into a local (listed in :attr:`assignments`).

    Parameters
    ----------
    names : dict
        Expression name -> the Python local it becomes in the generated code.
    """

    def __init__(self, names: dict[str, str]) -> None:
        self.names = names
        self.counts: dict[str, int] = {}
        self.hoisted: dict[str, str] = {}   # printed call -> local name
        self.assignments: list[tuple[str, ast.expr]] = []

    def count(self, tree: ast.expr) -> None:
        """First pass: count each call, so that repeated ones are computed once."""
        for node in ast.walk(tree):
            if isinstance(node, ast.Call):
                key = self._key(node)
                self.counts[key] = self.counts.get(key, 0) + 1

    def _key(self, node) -> str:
        saved, self.counts = self.counts, {}
        try:
            return print_expr(self.emit(node))
        finally:
            self.counts = saved

    def emit(self, node) -> ast.expr:
        """The generated code's tree for a checked tree."""
        if isinstance(node, ast.Constant):
            return ast.Constant(float(node.value))  # type: ignore[arg-type]  # checked: a number
        if isinstance(node, ast.Name):
            if node.id in CONSTANTS:
                return ast.Constant(CONSTANTS[node.id])
            return ast.Name(self.names[node.id], ast.Load())
        if isinstance(node, ast.BinOp):
            return ast.BinOp(self.emit(node.left), node.op, self.emit(node.right))
        if isinstance(node, ast.UnaryOp):
            operand = self.emit(node.operand)
            return operand if isinstance(node.op, ast.UAdd) else ast.UnaryOp(ast.USub(), operand)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            call = ast.Call(ast.Name(node.func.id, ast.Load()), [self.emit(node.args[0])], [])
            key = print_expr(call)
            if self.counts.get(key, 0) < 2:
                return call
            local = self.hoisted.get(key)
            if local is None:
                local = self.hoisted[key] = f"_c{len(self.hoisted)}"
                self.assignments.append((local, call))
            return ast.Name(local, ast.Load())
        raise AssertionError(f"unchecked node {type(node).__name__}")   # parse_expression refuses these

    def emit_sum(self, first: ast.expr, terms) -> ast.expr:
        """``first`` followed by the signed terms, left to right (a left-associated sum)."""
        out = first
        for sign, term in terms:
            out = ast.BinOp(out, ast.Add() if sign == "+" else ast.Sub(), self.emit(term))
        return out
