"""The continuous-time closed loop as one ODE, solved by scipy (the reference).

State: x (n), aleph, theta_1..theta_n stacked. The hysteresis (eq. 2) needs
dv/dt; v depends on (t, x, theta) only, so dv/dt is the directional derivative
of v along (1, x', theta'). It is computed exactly by complex step: one extra
evaluation of the law at ``(t, x, theta) + i eps (1, x', theta')``,
``dv/dt = Im v / eps`` with eps = 1e-30 - no subtraction, so no cancellation and
no finite difference in time (docs/equations.md, section 2).

A terminal event stops the solver where |e1| reaches ``violation_fraction`` of
the band edge (status ``bound_violated``).
"""

from __future__ import annotations

import cmath
import math

import numpy as np
from scipy.integrate import solve_ivp

from ..controller import PPTCLaw, resolve_band
from ..plant import backlash_move, backlash_rate

from .cases import Case
from .result import SimulationResult

__all__ = ["simulate_continuous", "ClosedLoopODE"]

_EPS = 1e-30


class ClosedLoopODE:
    """Right-hand side of the closed loop (eqs. 1, 2 and the laws of docs/equations.md, section 5)."""

    def __init__(self, case: Case, t0: float = 0.0) -> None:
        self.case = case
        self.plant = case.make_plant(t0)
        self.model = self.plant.model
        self.hyst = self.plant.hysteresis.params
        self.n = self.model.order
        band = resolve_band(case.controller, t0, self.plant.x[0])
        self.law = PPTCLaw(case.controller, band)
        sizes = self.law.sizes
        self.splits = np.cumsum([self.n + 1] + sizes)[:-1]

    def unpack(self, y: np.ndarray):
        parts = np.split(y, self.splits)
        return parts[0][: self.n].tolist(), float(parts[0][self.n]), [p.tolist() for p in parts[1:]]

    def initial_state(self, t0: float) -> np.ndarray:
        """[x0, aleph(t0+), theta0]; aleph jumps if v(t0) differs from the memory's v0."""
        p = self.case.controller
        x0 = np.array(self.plant.x)
        thetas = [np.zeros(s) for s in self.law.sizes] if p.theta0 is None else [np.array(t) for t in p.theta0]
        v_start = self.law.evaluate(t0, x0, thetas, check=False).v
        aleph = backlash_move(self.case.v0, self.case.aleph0, v_start, self.hyst)
        return np.concatenate([x0, [aleph], *thetas])

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        x, aleph, thetas = self.unpack(y)
        out = self.law.evaluate(t, x, thetas, check=False)
        dx = self.model.rhs(t, x, aleph)
        dth = self.law.theta_rate(thetas, out.g)
        xc = [x[i] + 1j * _EPS * dx[i] for i in range(self.n)]
        thc = [[tj + 1j * _EPS * dj for tj, dj in zip(th, d)] for th, d in zip(thetas, dth)]
        vdot = self.law.evaluate(t + 1j * _EPS, xc, thc, fn=cmath, check=False).v.imag / _EPS
        daleph = backlash_rate(out.v, aleph, vdot, self.hyst)
        return np.concatenate([dx, [daleph], *dth])

    def bound_event(self, t: float, y: np.ndarray) -> float:
        """violation_fraction - |e1|/edge: crosses zero downward at a violation."""
        omega = self.law.perf.omega(t)
        e1 = y[0] - self.law.ref(t)
        return self.case.controller.violation_fraction - self.law.band.ratio(e1, omega)


def simulate_continuous(
    case: Case,
    t_stop: float,
    t0: float = 0.0,
    t_eval: np.ndarray | None = None,
    rtol: float = 1e-11,
    atol: float = 1e-13,
    method: str = "LSODA",
) -> SimulationResult:
    """Integrate the continuous-time closed loop.

    Parameters
    ----------
    case : Case
    t_stop, t0 : float
        Horizon.
    t_eval : ndarray, optional
        Output times (default: every 1e-3 s).
    rtol, atol : float
        Solver tolerances (spec: LSODA, rtol 1e-11, atol 1e-13).
    method : str
        Any ``solve_ivp`` method.

    Returns
    -------
    SimulationResult
        At ``t_eval`` (truncated at a violation). ``extra`` holds the solver's
        ``nfev`` and the violation state.

    Raises
    ------
    RuntimeError
        If the solver fails.
    """
    ode = ClosedLoopODE(case, t0)
    if t_eval is None:
        t_eval = t0 + 1e-3 * np.arange(int(round((t_stop - t0) / 1e-3)) + 1)
    def event(t, y):
        return ode.bound_event(t, y)

    event.terminal = True       # type: ignore[attr-defined]  # solve_ivp reads an event's attributes
    event.direction = -1        # type: ignore[attr-defined]
    sol = solve_ivp(ode, (t0, t_stop), ode.initial_state(t0), method=method, t_eval=t_eval,
                    rtol=rtol, atol=atol, events=event)
    if sol.status == -1:
        raise RuntimeError(f"continuous reference: solver failed at t = {sol.t[-1] if sol.t.size else t0}: {sol.message}")
    return _result(ode, sol)


def _result(ode: "ClosedLoopODE", sol) -> SimulationResult:
    """The solver's solution as a :class:`SimulationResult`, the law evaluated at every output time."""
    n = ode.n
    v, e1, omega, ratio, norms = [], [], [], [], []
    for j, t in enumerate(sol.t):
        xj, _, thetas = ode.unpack(sol.y[:, j])
        out = ode.law.evaluate(t, xj, thetas, check=False)
        v.append(out.v)
        e1.append(out.e1)
        omega.append(out.omega)
        ratio.append(out.ratio)
        norms.append([math.hypot(*th) for th in thetas])
    status, message, vt, vr = "ok", "", None, None
    if sol.status == 1 and sol.t_events[0].size:
        vt = float(sol.t_events[0][0])
        ye = sol.y_events[0][0]
        vr = ode.law.band.ratio(ye[0] - ode.law.ref(vt), ode.law.perf.omega(vt))
        status = "bound_violated"
        message = f"prescribed performance bound violated at t = {vt:.9g} s (|e1|/edge = {vr:.6g})"
    return SimulationResult(
        time=sol.t, x=sol.y[:n].T, v=np.array(v), aleph=sol.y[n], e1=np.array(e1), omega=np.array(omega),
        ratio=np.array(ratio), theta_norms=np.array(norms).reshape(len(sol.t), n), status=status,
        message=message, violation_time=vt, violation_ratio=vr, extra={"nfev": sol.nfev},
    )
