"""The sampled-data MTN-PPTC controller: the object the controller FMU wraps.

State: time, the weights theta_1..theta_n, the regressors held since the last
evaluation, and the resolved band. Per communication point t_k (docs/equations.md, section 6):

1. :meth:`SampledController.output` reads x(t_k) and returns v_k (direct
   feedthrough) together with all diagnostics; it raises
   :class:`~pptc.controller.errors.BoundViolation` if |e1| has reached the
   detection fraction of the band edge;
2. :meth:`SampledController.advance` moves theta over [t_k, t_k + h] with the
   regressors of step 1 held (exact update).

With ``limits_known`` the command of step 1 is limited to what the actuator can apply and the
auxiliary states xi move in step 2 (:mod:`pptc.controller.actuator`, docs/equations.md, section 10).
"""

from __future__ import annotations

import math
from typing import Sequence

from .actuator import ActuatorCompensation
from .errors import InitialErrorOutsideBand
from .law import LawOutput, PPTCLaw
from .lawgen import compile_law, compile_theta_step
from .parameters import ControllerParameters
from .performance import Band, PerformanceFunction
from .trajectory import SineTrajectory

__all__ = ["SampledController", "resolve_band"]


def resolve_band(params: ControllerParameters, t0: float, x1_0: float, yr0: float | None = None) -> Band:
    """The band for this run; refuses e1(t0) outside it (docs/equations.md, section 3).

    Raises
    ------
    InitialErrorOutsideBand
        If |e1(t0)| >= violation_fraction of the band edge.
    """
    perf = PerformanceFunction(params.w1, params.w2, params.w3)
    ref = SineTrajectory(params.yr_amplitude, params.yr_frequency, params.yr_phase, params.yr_offset)
    e1 = x1_0 - (ref(t0) if yr0 is None else yr0)
    band = Band.symmetric() if params.band == "symmetric" else Band.asymmetric(params.delta, e1)
    omega = perf.omega(t0)
    if not math.isfinite(e1) or band.ratio(e1, omega) >= params.violation_fraction:
        lo, hi = band.edges(omega)
        raise InitialErrorOutsideBand(t0, e1, lo, hi)
    return band


class SampledController:
    """MTN-PPTC controller with zero-order-hold adaptation.

    Parameters
    ----------
    params : ControllerParameters
    t0 : float
        Start time.
    x1_0 : float
        Initial plant output, to check e1(t0) and resolve the asymmetric band.
    yr0 : float, optional
        Initial reference when y_r comes from outside (the internal sine otherwise).
    """

    def __init__(self, params: ControllerParameters, t0: float = 0.0, x1_0: float = 0.0,
                 yr0: float | None = None) -> None:
        self.params = params
        self.band = resolve_band(params, t0, x1_0, yr0)
        self.law = PPTCLaw(params, self.band)
        self._bind_law()
        if params.theta0 is None:
            self.thetas = [[0.0] * s for s in self.law.sizes]
        else:
            self.thetas = [[float(v) for v in th] for th in params.theta0]
            for i, (th, s) in enumerate(zip(self.thetas, self.law.sizes), start=1):
                if len(th) != s:
                    raise ValueError(f"controller parameter theta0[{i}] must have {s} weights, got {len(th)}")
        self.g = [[0.0] * s for s in self.law.sizes]
        self.t = float(t0)
        self.last: LawOutput | None = None
        self.actuator = ActuatorCompensation(params) if params.limits_known else None

    @classmethod
    def restored(cls, params: ControllerParameters, state: dict) -> "SampledController":
        """A controller rebuilt from :meth:`get_state` output, without the start-up checks.

        Restoring a saved state must not re-check e1(t0) against the band (the state's
        band is already resolved, and y_r may come from outside).
        """
        self = cls.__new__(cls)
        self.params = params
        self.band = Band(*state["band"])
        self.law = PPTCLaw(params, self.band)
        self._bind_law()
        sizes = self.law.sizes
        self.thetas = [[0.0] * s for s in sizes]
        self.g = [[0.0] * s for s in sizes]
        self.t = float(state["t"])
        self.last = None
        self.actuator = ActuatorCompensation(params) if params.limits_known else None
        self.set_state(state)
        return self

    @property
    def order(self) -> int:
        return self.params.order

    def _bind_law(self) -> None:
        """The law as straight-line code for this configuration (:mod:`pptc.controller.lawgen`, bit-identical to
        :meth:`PPTCLaw.evaluate`); the generic law where none is generated (the RBF approximator)."""
        self._evaluate = compile_law(self.law)
        self._step = compile_theta_step(self.law.sizes)

    def output(self, t: float, x: Sequence[float], yr: float | None = None) -> LawOutput:
        """Evaluate the law at ``(t, x)`` with the current theta; hold its regressors.

        ``yr`` replaces the internal reference when given.
        """
        fast, actuator = self._evaluate, self.actuator
        if actuator is None:
            out = fast(t, x, self.thetas, yr) if fast is not None else self.law.evaluate(t, x, self.thetas, yr=yr)
        else:
            xi = actuator.xi
            out = fast(t, x, self.thetas, xi, yr) if fast is not None else \
                self.law.evaluate(t, x, self.thetas, yr=yr, xi=xi)
            if math.isfinite(out.v):         # a non-finite command stays so: the evaluation reports it
                out.v = actuator.limit(out.v, t)
        self.g = out.g
        self.t = t
        self.last = out
        return out

    def advance(self, h: float) -> None:
        """Advance theta over one step ``h`` with the held regressors (exact update, docs/equations.md, section 6)."""
        E, F = self.law.step_coefficients(h)
        self.thetas = self._step(self.thetas, self.g, E, F)
        if self.actuator is not None:
            self.actuator.advance(h)
        self.t = self.t + h

    def theta_norms(self) -> list[float]:
        """Euclidean norm of each theta_i."""
        return [math.hypot(*th) for th in self.thetas]

    def get_state(self) -> dict:
        """A copy of every internal state (JSON-friendly)."""
        return {
            "t": self.t,
            "theta": [list(th) for th in self.thetas],
            "g": [list(gi) for gi in self.g],
            "band": [self.band.lo, self.band.hi],
            **({"actuator": self.actuator.get_state()} if self.actuator is not None else {}),
        }

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state`."""
        thetas = [[float(v) for v in th] for th in state["theta"]]
        g = [[float(v) for v in gi] for gi in state["g"]]
        sizes = self.law.sizes
        if [len(th) for th in thetas] != sizes or [len(gi) for gi in g] != sizes:
            raise ValueError(f"controller state must hold weight vectors of sizes {sizes}")
        band = Band(*state["band"])
        if band != self.band:
            self.band = band
            self.law = PPTCLaw(self.params, band)
            self._bind_law()
        self.thetas, self.g, self.t = thetas, g, float(state["t"])
        if self.actuator is not None and "actuator" in state:
            self.actuator.set_state(state["actuator"])
        self.last = None
