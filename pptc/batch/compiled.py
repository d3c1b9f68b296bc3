"""The batch engine's controller and plant on the compiled kernels (:mod:`pptc.batch.kernel`).

:class:`CompiledController` and :class:`CompiledPlant` have the interface of
:class:`pptc.batch.law_arrays.BatchController` and :class:`pptc.batch.plant_arrays.BatchPlant` (what
:mod:`pptc.batch.loop` calls), with the states as 2-D arrays (one row per point, one column per
state or weight: a point's values side by side) that the kernels read and write in place. The actuator limits stay numpy's
(``minimum``/``maximum`` are exact); everything with a rounding in it is the kernels'.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from ..controller.basis import mtn_size
from ..controller.lawgen import law_constants
from ..plant.integrate import substeps_for
from .kernel import shared_values, time_calls
from .plant_arrays import BatchPlant

__all__ = ["CompiledController", "CompiledPlant"]


def _rows(columns: dict, names, size: int) -> np.ndarray:
    """A (points, names) array: one row per point (a kernel reads a point's values side by side)."""
    return np.ascontiguousarray(np.array([np.broadcast_to(np.asarray(columns[k], dtype=float), (size,)) for k in names],
                                         dtype=float).reshape(len(names), size).T)


class _Out:
    """What the loop reads of a law evaluation: e1, the ratio, the regressors."""

    __slots__ = ("e1", "ratio", "g")

    def __init__(self, e1, ratio, g):
        self.e1, self.ratio, self.g = e1, ratio, g


class CompiledController:
    """The MTN controller of order n, MTN order m, for ``size`` points, on the kernels."""

    def __init__(self, n: int, m: int, columns: dict, size: int, h: float, module) -> None:
        self.n, self.m, self.h = n, m, h
        self.sizes = [mtn_size(i, m) for i in range(1, n + 1)]
        self.k = module
        table = law_constants(n)
        self.C = _rows(columns, [column for _, column, _ in table], size)
        self.time_columns = [i for i, (_, _, group) in enumerate(table) if group == "time"]
        self.SH = np.zeros(max(1, shared_values(n, m)))
        self._same_time_terms()
        sigma = _rows(columns, [f"sigma{i}" for i in range(1, n + 1)], size)
        self.E = np.array([[math.exp(-s * h) for s in row] for row in sigma.tolist()]).reshape(size, n)
        self.F = np.array([[-math.expm1(-s * h) / s for s in row] for row in sigma.tolist()]).reshape(size, n)
        self.NET = np.repeat(np.arange(n), self.sizes)
        weights = sum(self.sizes)
        self.TH = np.zeros((size, weights))
        self.G = np.zeros((size, weights))
        self.v_held = np.zeros(size)
        self._scratch(size)

    def _same_time_terms(self) -> None:
        """When every point has the same funnel and internal reference (the constants of group ``time``),
        what depends on them and the time alone (exp(-w3 t), omega, y_r) is computed once a step by
        ``law_shared`` (the same expressions as the law's, so the same values)."""
        T = self.C[:, self.time_columns]
        self.same = T.shape[0] > 0 and bool(np.all(T == T[0]))

    def _scratch(self, size: int) -> None:
        self.V, self.E1, self.RATIO = np.empty(size), np.empty(size), np.empty(size)
        self.BAD = np.zeros(size, dtype=np.bool_)

    def output(self, t: float, x, yr=None):
        """As :meth:`pptc.batch.law_arrays.BatchController.output` (``x``: :attr:`CompiledPlant.x`)."""
        X = np.ascontiguousarray(x.T)
        if self.same:
            self.k.law_shared(t, self.C[0], self.SH)
        self.k.law(t, yr is not None, 0.0 if yr is None else float(yr), self.same, self.SH, X, self.TH, self.C, self.V,
                   self.E1, self.RATIO, self.BAD, self.G)
        violated = self.BAD.copy()
        finite = np.isfinite(self.V)
        good = finite & ~violated
        v = np.where(good, self.V, self.v_held)
        self.v_held = v
        return v, _Out(self.E1.copy(), self.RATIO.copy(), self.G), violated, ~finite & ~violated

    def advance(self, g=None) -> None:
        """The exact weight update with the regressors of the last :meth:`output` (kept by :meth:`take`)."""
        self.k.theta(self.TH, self.G, self.E, self.F, self.NET)

    @staticmethod
    def kept_regressors(g, keep):
        """The regressors to advance with after :meth:`take` (they are the controller's own: None)."""
        return None

    def take(self, keep: np.ndarray) -> None:
        self.C, self.E, self.F, self.TH, self.G = (a[keep] for a in (self.C, self.E, self.F, self.TH, self.G))
        self._same_time_terms()
        self.v_held = self.v_held[keep]
        self._scratch(keep.size)

    def theta_norms(self) -> list:
        out, start = [], 0
        for s in self.sizes:
            out.append(np.sqrt((self.TH[:, start:start + s] ** 2).sum(axis=1)))
            start += s
        return out


class CompiledPlant:
    """The plant of one description for ``size`` points, on the kernels (see :class:`pptc.batch.plant_arrays.BatchPlant`)."""

    def __init__(self, desc, settings: dict, size: int, t0: float, h: float, signs, module) -> None:
        n = self.order = desc.order
        self.k = module
        self.X = _rows(settings, [f"x{i}_0" for i in range(1, n + 1)], size)
        self.v = np.array(np.broadcast_to(np.asarray(settings["v0"], dtype=float), (size,)))
        self.aleph = np.array(np.broadcast_to(np.asarray(settings["aleph0"], dtype=float), (size,)))
        self.applied_before: tuple | None = None
        self.t = float(t0)
        max_substep = np.unique(np.asarray(settings["max_substep"], dtype=float))
        if max_substep.size != 1:
            raise ValueError("parameter max_substep must be the same for every point of a batch")
        self.substeps = substeps_for(h, float(max_substep[0]))
        self.iota, self.Lambda, self.hbar = (np.ascontiguousarray(np.broadcast_to(np.asarray(settings[k], dtype=float),
                                                                                  (size,))) for k in ("iota", "Lambda", "hbar"))
        self.PP = _rows(settings, list(desc.parameters), size) if desc.parameters else np.zeros((size, 0))
        self.S = np.ascontiguousarray(np.asarray(signs, dtype=float).reshape(n, size).T) if signs is not None \
            else np.zeros((size, 0))
        self.limits = {k: (np.asarray(settings[k], dtype=float) if np.ndim(settings[k]) else float(settings[k]))
                       for k in desc.limits}
        self.LOST = np.zeros(size, dtype=np.bool_)
        self.OUT = np.empty(size)
        self.TT = np.empty((self.substeps, max(1, time_calls(desc))))

    @property
    def x(self):
        """The states as n rows of one value per point (views of :attr:`X`)."""
        return self.X.T

    applied_for: Callable[..., np.ndarray] = BatchPlant.applied_for       # the limits: minimum and maximum, the same on both paths

    def aleph_for(self, applied):
        self.k.hysteresis(self.v, self.aleph, np.ascontiguousarray(applied, dtype=float), self.iota, self.Lambda,
                          self.hbar, self.OUT)
        return self.OUT.copy()

    def hold(self, applied, aleph) -> None:
        if self.limits:
            self.applied_before = (applied, self.t)
        self.v, self.aleph = np.ascontiguousarray(applied, dtype=float), aleph

    def step(self, t: float, h: float):
        self.k.advance_pre(t, h, self.substeps, self.TT)
        self.k.advance(t, h, self.substeps, self.TT, self.X, self.aleph, self.PP, self.S, self.LOST)
        self.t = t + h
        return ~np.isfinite(self.X.sum(axis=1)) | self.LOST

    def take(self, keep: np.ndarray) -> None:
        self.X, self.PP, self.S = (a[keep] for a in (self.X, self.PP, self.S))
        self.iota, self.Lambda, self.hbar = (a[keep] for a in (self.iota, self.Lambda, self.hbar))
        self.v, self.aleph = self.v[keep], self.aleph[keep]
        if self.applied_before is not None:
            self.applied_before = (self.applied_before[0][keep], self.applied_before[1])
        self.limits = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in self.limits.items()}
        self.LOST, self.OUT = np.zeros(keep.size, dtype=np.bool_), np.empty(keep.size)
