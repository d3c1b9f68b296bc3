"""Evaluate the law at a communication point, or hold the last valid outputs.

What the controller gives its importer at t_k (docs/equations.md, section 6): the law's command v_k and its
diagnostics, named and in one fixed order (:func:`output_names`), with a status. A sample at
which the law must not be applied - an input that is NaN or infinite, |e1| at the detection
fraction of the band edge (eq. 14 would wrap past the edge), a command that became non-finite
- gives the true e1, y_r, omega and band edges of that sample, and holds v, zeta1 and z_i at
their last valid values (the failure is reported by the status and a message; the weights
must then not be advanced).

Pure Python; never imports any FMI code.
"""

from __future__ import annotations

import math
from typing import Sequence

from .controller import SampledController
from .errors import BoundViolation
from .law import LawOutput

__all__ = ["STATUS_OK", "STATUS_BOUND_VIOLATED", "STATUS_INVALID_INPUT", "LAW_OUTPUTS", "output_names",
           "Evaluation", "Evaluator"]

STATUS_OK, STATUS_BOUND_VIOLATED, STATUS_INVALID_INPUT = 0, 1, 2
"""Evaluation status: ok; bound violated (|e1| >= violation_fraction of the edge); invalid input or command."""

LAW_OUTPUTS = (
    ("v", "control command v (eq. 69)"),
    ("yr", "reference y_r(t)"),
    ("e1", "tracking error e1 = x1 - y_r"),
    ("zeta1", "transformed error zeta1 (eq. 14)"),
    ("omega", "performance function omega(t) (eq. 10)"),
    ("band_lower", "lower edge of the band for e1"),
    ("band_upper", "upper edge of the band for e1"),
    ("bound_ratio", "|e1| over the band edge on its side (1 at the edge)"),
)
"""The outputs of one evaluation before z2..zn, with their meaning (see :func:`output_names`)."""


def output_names(order: int) -> list[tuple[str, str]]:
    """``(name, description)`` of every value of an :class:`Evaluation`, in the order of ``values``.

    :data:`LAW_OUTPUTS`, then ``z2``..``zn`` (eqs. 23-69: z_i = x_i - alpha_{i-1}).
    """
    return list(LAW_OUTPUTS) + [(f"z{i}", f"backstepping error z{i} = x{i} - alpha{i - 1}")
                                for i in range(2, order + 1)]


class Evaluation:
    """The outputs at one sample.

    Attributes
    ----------
    values : tuple of float
        In the order of :func:`output_names`.
    status : int
        :data:`STATUS_OK`, :data:`STATUS_BOUND_VIOLATED` or :data:`STATUS_INVALID_INPUT`.
    failure : str or None
        Why the law was not applied (None when ``status`` is ok).
    law : LawOutput
        The law's output (held values on a failure).
    """

    __slots__ = ("values", "status", "failure", "law")

    def __init__(self, values: tuple, status: int, failure: str | None, law: LawOutput) -> None:
        self.values, self.status, self.failure, self.law = values, status, failure, law

    def as_dict(self) -> dict:
        """Output name -> value."""
        return dict(zip((name for name, _ in output_names(len(self.law.z))), self.values))


class Evaluator:
    """Evaluates a :class:`SampledController`, holding the last valid outputs on a failure.

    Parameters
    ----------
    controller : SampledController
        May be replaced later (``evaluator.controller = ...``); the held outputs are kept.
    """

    def __init__(self, controller: SampledController) -> None:
        self.controller = controller
        self.last_valid: LawOutput | None = None

    def evaluate(self, t: float, x: Sequence[float], yr: float | None = None) -> Evaluation:
        """The outputs at ``(t, x)`` (``yr`` replaces the internal reference when given).

        On success the controller holds the regressors for :meth:`SampledController.advance`.
        """
        ctrl = self.controller
        status, failure = STATUS_OK, None
        if not math.isfinite(sum(x) + (0.0 if yr is None else yr)):   # a NaN or inf somewhere: find it
            names = [f"x{i}" for i in range(1, len(x) + 1)] + (["yr_in"] if yr is not None else [])
            for name, value in zip(names, list(x) + ([yr] if yr is not None else [])):
                if not math.isfinite(value):
                    break
            ref = ctrl.law.ref(t) if yr is None else yr
            out = self._held(t, ref, x[0] - ref, float("nan"))
            status, failure = STATUS_INVALID_INPUT, f"input {name} = {value} is not finite at t = {t:.9g} s"
        else:
            try:
                out = ctrl.output(t, x, yr)
            except BoundViolation as exc:
                out = self._held(t, x[0] - exc.e1, exc.e1, exc.ratio)
                status, failure = STATUS_BOUND_VIOLATED, f"{exc} (x = {x})"
            else:
                if math.isfinite(out.v):
                    self.last_valid = out
                else:
                    out = self._held(t, out.yr, out.e1, out.ratio)
                    status, failure = STATUS_INVALID_INPUT, (f"control command v became non-finite at "
                                                             f"t = {t:.9g} s (x = {x})")
        band = ctrl.band
        values = (out.v, out.yr, out.e1, out.zeta1, out.omega, band.lo * out.omega, band.hi * out.omega,
                  out.ratio, *out.z[1:])
        return Evaluation(values, status, failure, out)

    def _held(self, t: float, yr: float, e1: float, ratio: float) -> LawOutput:
        """Outputs at a failed sample: the true e1 and funnel, the last valid v, zeta1 and z."""
        last = self.last_valid
        omega = self.controller.law.perf.omega(t)
        n = self.controller.order
        return LawOutput(v=last.v if last else 0.0, yr=yr, e1=e1, zeta1=last.zeta1 if last else 0.0, omega=omega,
                         z=list(last.z) if last else [0.0] * n, alpha=list(last.alpha) if last else [],
                         g=None, ratio=ratio)

    def get_state(self) -> list | None:
        """The held outputs (JSON-friendly): ``[v, zeta1, z, alpha]`` of the last valid sample, or None."""
        last = self.last_valid
        return None if last is None else [last.v, last.zeta1, list(last.z), list(last.alpha)]

    def set_state(self, state: list | None) -> None:
        """Restore :meth:`get_state` output."""
        self.last_valid = None if state is None else LawOutput(state[0], 0.0, 0.0, state[1], 0.0, state[2], state[3],
                                                                None, 0.0)
