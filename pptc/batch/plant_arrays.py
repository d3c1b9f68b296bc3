"""The sampled-data plant over a batch of study points, every state an array with one entry per point.

What :class:`pptc.plant.HystereticPlant` does for one point (module :mod:`pptc.plant.plant`), for
many at once: at a communication point the held input, after the actuator limits
(:mod:`pptc.plant.limits`), moves the hysteresis memory by the exact jump of eq. (2)
(:func:`backlash_move_array`); the state is then integrated over the step
with aleph held by the description's RK4 step (:attr:`pptc.plant.PlantDescription.step_form` printed
over arrays by :mod:`pptc.batch.arraycode`: the FMU's lines with numpy's functions). Any setting may differ from point to point except the
number of RK4 substeps (one ``max_substep`` per batch).

A step that a point's FMU would discard (a state that is not finite, an input gain that reached 0
or changed sign) is reported in :meth:`BatchPlant.step`'s mask; the point's state is then
meaningless and the caller stops using it.
"""

from __future__ import annotations

import numpy as np

from ..plant.integrate import substeps_for
from .arraycode import compile_array

__all__ = ["BatchPlant", "backlash_array_constants", "backlash_move_array"]


def _column(value, size: int) -> np.ndarray:
    return np.array(value, dtype=float) if np.ndim(value) else np.full(size, float(value))


def backlash_array_constants(hbar, iota, Lambda):
    """``(iota, (iota - Lambda) / hbar, -hbar)``: the per-point constants of :func:`backlash_move_array`."""
    return iota, (iota - Lambda) / hbar, -hbar


def backlash_move_array(v0, aleph0, v1, iota, size, rate):
    """:func:`pptc.plant.hysteresis.backlash_move` over a batch of points: every argument a float or a numpy array with one
    entry per point, ``iota, size, rate`` from :func:`backlash_array_constants`.

    The same operations on the same values: with ``back = v0 - v1`` (= -(v1 - v0) exactly), the
    scalar's ``c = copysign(1, v1 - v0) (Lambda - iota) / hbar`` is ``copysign(size, back)`` (iota >
    Lambda; a sign and a division commute exactly, and ``Lambda - iota = -(iota - Lambda)``), and
    ``exp(-hbar |v1 - v0|)`` is ``exp(rate |back|)``; a point that does not move keeps aleph0. Only
    numpy's exp may differ from math's in the last bit.

    >>> from pptc.plant.hysteresis import HysteresisParameters, backlash_move
    >>> p = HysteresisParameters()
    >>> k = backlash_array_constants(p.hbar, p.iota, p.Lambda)
    >>> moved = backlash_move_array(np.zeros(3), np.zeros(3), np.array([1.0, -0.5, 0.0]), *k)
    >>> [bool(abs(a - backlash_move(0.0, 0.0, v, p)) <= 2e-16 * abs(a)) for a, v in zip(moved, (1.0, -0.5))]
    [True, True]
    >>> float(moved[2])
    0.0
    """
    back = v0 - v1
    c = np.copysign(size, back)
    w0 = aleph0 - iota * v0
    w1 = c + (w0 - c) * np.exp(rate * np.abs(back))
    return np.where(back == 0.0, aleph0, iota * v1 + w1)


class BatchPlant:
    """The plant of one description for ``size`` points.

    Parameters
    ----------
    desc : PlantDescription
    settings : dict
        Every name of :func:`pptc.plant.settings.plant_settings`, each a float (the same for all points)
        or a sequence of one value per point, checked already (:func:`pptc.plant.settings.make_plant`
        for each point).
    size : int
        Number of points.
    t0 : float
        Start time.
    h : float
        Communication step.
    signs : sequence of arrays, optional
        With input gains: the sign of each g_i at the start, per point.
    """

    def __init__(self, desc, settings: dict, size: int, t0: float, h: float, signs=None) -> None:
        n = desc.order
        self.order = n
        self.x = [_column(settings[f"x{i}_0"], size) for i in range(1, n + 1)]
        self.v = _column(settings["v0"], size)
        self.aleph = _column(settings["aleph0"], size)
        # the limiter's memory (a_{k-1} per point, t_{k-1}); None before the first point
        self.applied_before: tuple[np.ndarray, float] | None = None
        self.t = float(t0)
        max_substep = np.unique(np.asarray(settings["max_substep"], dtype=float))
        if max_substep.size != 1:
            raise ValueError("parameter max_substep must be the same for every point of a batch")
        self.substeps = substeps_for(h, float(max_substep[0]))
        self._desc = desc
        self._settings = {k: _scalar_or_column(v) for k, v in settings.items()}
        self._signs = None if signs is None else [np.asarray(s, dtype=float) for s in signs]
        self._bind()

    def _bind(self) -> None:
        """The settings the step loop reads, and the generated RK4 with the parameters bound."""
        desc, settings = self._desc, self._settings
        self.hysteresis = backlash_array_constants(settings["hbar"], settings["iota"], settings["Lambda"])
        self.limits = {k: settings[k] for k in desc.limits}
        signs = []
        if desc.has_gains:
            if self._signs is None or len(self._signs) != desc.order:
                raise ValueError(f"plant {desc.name} has input gains: a batch needs their {desc.order} signs")
            signs = list(self._signs)
        constants = [settings[p] for p in desc.parameters] + signs
        self._advance = compile_array(desc.step_form, constants)

    def applied_for(self, v: np.ndarray) -> np.ndarray:
        """The value of ``v`` the hysteresis gets now, after the actuator limits (without committing)."""
        limits = self.limits
        if not limits:
            return v
        rate = limits.get("v_rate_max")
        if rate is not None and self.applied_before is not None:
            previous, t_previous = self.applied_before
            room = rate * (self.t - t_previous)
            v = np.minimum(np.maximum(v, previous - room), previous + room)
        if "v_min" in limits:
            v = np.maximum(v, limits["v_min"])
        if "v_max" in limits:
            v = np.minimum(v, limits["v_max"])
        return v

    def aleph_for(self, applied: np.ndarray) -> np.ndarray:
        """aleph that holding the limited input ``applied`` would give (without committing)."""
        return backlash_move_array(self.v, self.aleph, applied, *self.hysteresis)

    def hold(self, applied: np.ndarray, aleph: np.ndarray) -> None:
        """Commit the input ``applied`` (from :meth:`applied_for`) and the aleph it gives (:meth:`aleph_for`)."""
        if self.limits:
            self.applied_before = (applied, self.t)
        self.v, self.aleph = applied, aleph

    def step(self, t: float, h: float) -> np.ndarray:
        """Integrate every point from ``t`` to ``t + h`` with aleph held; returns the mask of the points
        whose step failed (a state not finite, an input gain lost)."""
        x, lost = self._advance(t, self.x, self.aleph, h, self.substeps)
        self.x = x
        self.t = t + h
        total = x[0]
        for xi in x[1:]:
            total = total + xi
        return ~np.isfinite(total) | lost

    def take(self, keep: np.ndarray) -> None:
        """Keep only the points ``keep`` (an index array), in that order."""
        self.x = [xi[keep] for xi in self.x]
        self.v, self.aleph = self.v[keep], self.aleph[keep]
        if self.applied_before is not None:
            self.applied_before = (self.applied_before[0][keep], self.applied_before[1])
        self._settings = {k: (v[keep] if isinstance(v, np.ndarray) else v) for k, v in self._settings.items()}
        if self._signs is not None:
            self._signs = [s[keep] for s in self._signs]
        self._bind()


def _scalar_or_column(value):
    """A float stays a float (cheaper arithmetic), a sequence becomes an array."""
    return np.asarray(value, dtype=float) if np.ndim(value) else float(value)
