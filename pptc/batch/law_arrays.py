"""The sampled-data MTN-PPTC controller over a batch of study points, every state an array per point.

What :class:`pptc.controller.SampledController` and :class:`pptc.controller.evaluation.Evaluator` do
for one point, for many at once: at t_k the law (eqs. 23-69, the form of
:func:`pptc.controller.lawgen.law_form` printed over arrays by :mod:`pptc.batch.arraycode`) gives v_k
and the regressors;
a point at or past the detection fraction of its band edge (eq. 14) or whose command is not finite
holds its last valid v (as the controller FMU does) and is reported; over the step the weights take
the exact update ``theta <- E theta + F g`` (docs/equations.md, section 6) with E_i = exp(-sigma_i h),
F_i = (1 - E_i) / sigma_i computed per point as the scalar controller computes them.

Order n and MTN order m are the batch's; every other parameter, and the resolved band, may differ
from point to point. With the RBF approximator the grids (centres and half-widths) are the batch's
too, and each network's basis is :class:`ArrayRBF`, the operations of
:class:`pptc.controller.basis.RBFBasis` over arrays.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..controller.basis import RBFBasis, mtn_size
from ..controller.lawgen import compile_theta_step, law_constants, law_form
from .arraycode import compile_array

__all__ = ["BatchController", "ArrayRBF"]


def _value(values):
    """One float when every point has the same value (cheaper arithmetic), else an array."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0:
        return float(arr)
    return float(arr[0]) if arr.size and np.all(arr == arr[0]) else arr


class ArrayRBF:
    """:class:`pptc.controller.basis.RBFBasis` for arrays of points: the same centres and widths, the
    same operations (``(s_d - c) / w``, ``exp(-(u u))``, the outer products in the same order)."""

    def __init__(self, counts, half_widths) -> None:
        basis = RBFBasis(counts, half_widths)
        self.size = basis.size
        self.centres = [c[:, None] for c in basis.centres]
        self.widths = basis.widths

    def __call__(self, s) -> list:
        out: Any = None
        for d, (centres, width) in enumerate(zip(self.centres, self.widths)):
            u = (np.asarray(s[d])[None, :] - centres) / width
            g = np.exp(-(u * u))
            out = g if out is None else (out[:, None, :] * g[None, :, :]).reshape(-1, g.shape[1])
        return list(out)


class BatchController:
    """The MTN controller of order ``n``, MTN order ``m``, for ``size`` points.

    Parameters
    ----------
    n, m : int
    columns : dict
        Per point (a sequence, or one float for all): ``k1..kn``, ``r1..rn``, ``sigma1..sigman``,
        ``iota_c`` and the columns of :data:`pptc.controller.lawgen.LAW_CONSTANTS` (``lo``, ``hi``, ``a``, ``b``: the resolved band,
        :class:`pptc.controller.Band`). Checked already (:func:`pptc.controller.resolve_band` per point).
    size : int
    h : float
        Communication step.
    rbf : sequence, optional
        For the RBF approximator: ``(centres per input, half-widths)`` of each network.
    """

    def __init__(self, n: int, m: int, columns: dict, size: int, h: float, rbf=None) -> None:
        self.n, self.m, self.h = n, m, h
        self.bases = None if rbf is None else [ArrayRBF(counts, widths) for counts, widths in rbf]
        self.sizes = [mtn_size(i, m) for i in range(1, n + 1)] if self.bases is None else [b.size for b in self.bases]
        self._columns = {k: np.broadcast_to(np.asarray(v, dtype=float), (size,)).copy() for k, v in columns.items()}
        self.thetas = [[np.zeros(size) for _ in range(s)] for s in self.sizes]
        self.v_held = np.zeros(size)
        self._step = compile_theta_step(self.sizes)
        self._bind()

    def _bind(self) -> None:
        c, n, h = self._columns, self.n, self.h
        form = law_form(self.n, self.m, None if self.bases is None else tuple(self.sizes))
        constants = [_value(c[column]) for _, column, _ in law_constants(n)]
        self._evaluate = compile_array(form, constants + ([] if self.bases is None else list(self.bases)))
        E, F = [], []
        for i in range(1, n + 1):       # per point, with math as the scalar controller (PPTCLaw.step_coefficients)
            sigma = c[f"sigma{i}"]
            E.append(_value([math.exp(-s * h) for s in sigma.tolist()]))
            F.append(_value([-math.expm1(-s * h) / s for s in sigma.tolist()]))
        self._E, self._F = E, F

    def output(self, t: float, x, yr=None):
        """The law at ``t`` for the states ``x`` (n arrays): ``(v, out, violated, invalid)``.

        ``v`` is the command each point's FMU outputs (its last valid one where the sample failed),
        ``out`` the law's :class:`~pptc.controller.law.LawOutput` (e1, the ratio |e1|/edge and the
        regressors ``g``), ``violated`` the points at or past the detection fraction of the edge,
        ``invalid`` those whose command is not finite.
        """
        out, violated = self._evaluate(t, x, self.thetas, yr)
        finite = np.isfinite(out.v)
        good = finite & ~violated
        v = np.where(good, out.v, self.v_held)
        self.v_held = v
        return v, out, violated, ~finite & ~violated

    def advance(self, g) -> None:
        """The exact weight update over the step with the regressors ``g`` of the last :meth:`output`."""
        self.thetas = self._step(self.thetas, g, self._E, self._F)

    @staticmethod
    def kept_regressors(g, keep):
        """The regressors ``g`` of the points ``keep``, to advance with after :meth:`take`."""
        return [[w[keep] for w in gi] for gi in g]

    def take(self, keep: np.ndarray) -> None:
        """Keep only the points ``keep`` (an index array), in that order."""
        self._columns = {k: v[keep] for k, v in self._columns.items()}
        self.thetas = [[w[keep] for w in th] for th in self.thetas]
        self.v_held = self.v_held[keep]
        self._bind()

    def theta_norms(self) -> list:
        """Euclidean norm of each theta_i, per point."""
        return [np.sqrt(sum(w * w for w in th)) for th in self.thetas]
