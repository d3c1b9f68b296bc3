"""The batch engine's controller and plant on the compiled kernels (:mod:`pptc.batch.kernel`).

:class:`CompiledController` and :class:`CompiledPlant` have the interface of
:class:`pptc.controller.batch.BatchController` and :class:`pptc.plant.batch.BatchPlant` (what
:mod:`pptc.batch.loop` calls), with the states as 2-D arrays (one row per point, one column per
state or weight: a point's values side by side) that the kernels read and write in place. The actuator limits stay numpy's
(``minimum``/``maximum`` are exact); everything with a rounding in it is the kernels'.
"""

from __future__ import annotations

import math

import numpy as np

from ..controller.basis import mtn_size
from ..controller.batch import LAW_CONSTANTS
from ..plant.batch import BatchPlant
from ..plant.integrate import substeps_for
from .kernel import time_calls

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
        names = list(LAW_CONSTANTS) + [f"k{i}" for i in range(1, n + 1)] + [f"r{i}" for i in range(1, n + 1)] + \
            ["iota_c"]
        self.C = _rows(columns, names, size)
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
        """When every point has the same w1..offset, exp(-w3 t) and the internal y_r are computed once a
        step (the same expressions in the same order as the law's, so the same values)."""
        C = self.C
        same = C.shape[0] > 0 and bool(np.all(C[:, :7] == C[0, :7]))
        self.same = same
        self.w3, self.amp, self.freq, self.phase, self.offset = (float(C[0, i]) for i in (2, 3, 4, 5, 6)) if same \
            else (0.0,) * 5

    def _scratch(self, size: int) -> None:
        self.V, self.E1, self.RATIO = np.empty(size), np.empty(size), np.empty(size)
        self.BAD = np.zeros(size, dtype=np.bool_)

    def output(self, t: float, x, yr=None):
        """As :meth:`pptc.controller.batch.BatchController.output` (``x``: :attr:`CompiledPlant.x`)."""
        X = np.ascontiguousarray(x.T)
        ex = yr_same = 0.0
        if self.same:
            ex = math.exp(-self.w3 * t)
            yr_same = self.amp * math.sin(self.freq * t + self.phase) + self.offset
        self.k.law(t, yr is not None, 0.0 if yr is None else float(yr), self.same, ex, yr_same, X, self.TH, self.C, self.V, self.E1,
                   self.RATIO, self.BAD, self.G)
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
    """The plant of one description for ``size`` points, on the kernels (see :class:`pptc.plant.batch.BatchPlant`)."""

    def __init__(self, desc, settings: dict, size: int, t0: float, h: float, signs, module) -> None:
        n = self.order = desc.order
        self.k = module
        self.X = _rows(settings, [f"x{i}_0" for i in range(1, n + 1)], size)
        self.v = np.array(np.broadcast_to(np.asarray(settings["v0"], dtype=float), (size,)))
        self.aleph = np.array(np.broadcast_to(np.asarray(settings["aleph0"], dtype=float), (size,)))
        self.applied_before = None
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

    applied_for = BatchPlant.applied_for       # the limits: minimum and maximum, the same on both paths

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
