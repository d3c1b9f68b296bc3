"""The numpy target of a form (:mod:`pptc.plant.codeform`): the FMUs' lines over arrays of points.

The batch engine's numpy path (used where numba is missing or turned off, and for the RBF
approximator) prints the same form as the FMU's scalar code, with three differences and no
others: a value may be a numpy array with one entry per point; a conditional expression is
``numpy.where``; and a :class:`~pptc.plant.codeform.Guard` marks the points where it holds in
``_bad`` instead of raising, so the function returns ``(result, bad)``. The functions are
numpy's for arrays and math's for floats (a value that is the same for every point, such as
omega(t), gets the scalar code's bits). numpy's ``exp`` and ``tan`` differ from libm's in the last
bit for about 5 % of arguments, which is why the compiled kernels (:mod:`pptc.batch.kernel`) are
the default.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..controller.law import LawOutput
from ..controller.codeform import Form as _LawForm
from ..plant.codeform import Form as _StepForm
from ..plant.codeform import function_source, print_expr
from ..plant.expressions import FUNCTIONS

__all__ = ["array_source", "compile_array", "AnyForm"]

AnyForm = _StepForm | _LawForm
"""A form of either model package (each has its own copy of :mod:`pptc.plant.codeform`)."""

_NUMPY_NAMES = {"atan": "arctan"}


def _either(scalar, array):
    """``scalar`` (math's) for a float, ``array`` (numpy's) for an array."""
    def function(value):
        return scalar(value) if value.__class__ is float else array(value)
    return function


_FUNCTIONS = {f"_f_{name}": _either(abs if name == "abs" else getattr(math, name),
                                    getattr(np, _NUMPY_NAMES.get(name, name))) for name in FUNCTIONS}


def _mark(guard, indent: str) -> list[str]:
    return [f"{indent}_bad = _bad | ({print_expr(guard.condition, conditional=_where)})"]


def _where(test: str, body: str, orelse: str) -> str:
    return f"_where({test}, {body}, {orelse})"


def array_source(form: AnyForm) -> str:
    """Python source of ``_make(<constants>) -> <name>(<inputs>) -> (result, bad)`` over arrays."""
    return function_source(form, conditional=_where, guard=_mark, before=("_bad = False",),  # type: ignore[arg-type]
                           returned="{}, _bad")       # either copy's form: the printer reads kind, not the class


@functools.lru_cache(maxsize=64)
def _factory(form: AnyForm):
    namespace = {"__builtins__": {}, "_range": range, "_where": np.where, "_LawOutput": LawOutput, **_FUNCTIONS}
    exec(compile(array_source(form), f"<array {form.name}>", "exec"), namespace)  # noqa: S102 - our own source
    return namespace["_make"]


def compile_array(form: AnyForm, constants):
    """The form's function over arrays with its constants bound (floats, or arrays of one value per
    point, in the form's constant order); compiled once per form and process."""
    return _factory(form)(*constants)
