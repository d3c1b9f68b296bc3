"""An independent reading of a checked expression tree (tests only): evaluate it by walking it, to
check the code :mod:`pptc.plant.codegen` prints from the same tree."""

import ast
import math
import operator

OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.Pow: operator.pow}


def walk(node, env):
    """Evaluate a checked tree by walking it: a second, independent reading of the same expression."""
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        return math.pi if node.id == "pi" else env[node.id]
    if isinstance(node, ast.BinOp):
        return OPS[type(node.op)](walk(node.left, env), walk(node.right, env))
    if isinstance(node, ast.UnaryOp):
        value = walk(node.operand, env)
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.Call):
        fn = abs if node.func.id == "abs" else getattr(math, node.func.id)
        return fn(walk(node.args[0], env))
    raise AssertionError(node)


__all__ = ["walk"]
