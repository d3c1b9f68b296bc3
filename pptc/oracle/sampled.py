"""Sampled-data closed loop with zero-order hold on v (docs/equations.md, section 6).

The loop is the Gauss-Seidel co-simulation in miniature, using the same
:class:`pptc.plant.HystereticPlant` and :class:`pptc.controller.SampledController` that
the FMUs wrap. At each point t_k = t0 + k h (integer counter)::

    v_k = controller.output(t_k, x(t_k))     # direct feedthrough
    aleph_k = plant.set_input(v_k)           # exact hysteresis jump
    record x(t_k), v_k, aleph_k, e1(t_k)
    plant.step(t_k, h); controller.advance(h)
"""

from __future__ import annotations

import math

import numpy as np

from ..controller import BoundViolation, SampledController
from ..errors import InputError

from .cases import Case
from .result import SimulationResult

__all__ = ["simulate_sampled"]


def simulate_sampled(case: Case, h: float, t_stop: float, t0: float = 0.0) -> SimulationResult:
    """Run the sampled-data loop from ``t0`` to ``t_stop`` with step ``h``.

    Parameters
    ----------
    case : Case
    h : float
        Communication step (> 0).
    t_stop : float
        End time; the number of steps is ``round((t_stop - t0) / h)``.
    t0 : float

    Returns
    -------
    SimulationResult
        Samples at t_0 .. t_N. A bound violation ends the run with status
        ``bound_violated``; the samples before it are kept.
    """
    if not h > 0:
        raise InputError(f"step h must be > 0, got {h}")
    if not t_stop > t0:
        raise InputError(f"t_stop must be > t0, got t_stop={t_stop}, t0={t0}")
    n_steps = int(round((t_stop - t0) / h))
    plant = case.make_plant(t0)
    ctrl = SampledController(case.controller, t0, plant.x[0])
    n = plant.order
    rows: list[tuple] = []
    append = rows.append
    status, message, vt, vr = "ok", "", None, None
    for k in range(n_steps + 1):
        t = t0 + k * h
        x = plant.x
        try:
            out = ctrl.output(t, x)
        except BoundViolation as exc:
            status, message, vt, vr = "bound_violated", str(exc), exc.t, exc.ratio
            break
        aleph = plant.set_input(out.v)
        if not (math.isfinite(out.v) and math.isfinite(aleph)):
            status, message, vt = "error", f"non-finite control signal at t = {t:.9g} s", t
            break
        append((t, *x, out.v, aleph, out.e1, out.omega, out.ratio, *ctrl.theta_norms()))
        if k == n_steps:
            break
        plant.step(t, h)
        ctrl.advance(h)
    data = np.array(rows, dtype=float).reshape(-1, 6 + 2 * n)
    return SimulationResult(
        time=data[:, 0], x=data[:, 1:1 + n], v=data[:, 1 + n], aleph=data[:, 2 + n], e1=data[:, 3 + n],
        omega=data[:, 4 + n], ratio=data[:, 5 + n], theta_norms=data[:, 6 + n:],
        status=status, message=message, violation_time=vt, violation_ratio=vr,
    )
