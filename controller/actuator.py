"""The controller that knows its actuator: the limiter it applies to its own command and the
auxiliary system that keeps the design from winding up (docs/equations.md, section 10).

At a communication point t_k the law gives the command v_c (with the compensated errors
z_i - xi_i); the controller sends

    v_k = clip(v_c, a_{k-1} - v_rate_max (t_k - t_{k-1}), a_{k-1} + v_rate_max (t_k - t_{k-1}))
    v_k = clip(v_k, v_min, v_max)

(the rate part only after the first point and when v_rate_max > 0): the plant's own limiter,
:class:`pptc.plant.limits.ActuatorLimiter` (``controller/limits.py`` is that file, so each FMU ships its
own copy), so what the controller sends is what the actuator applies. Over
[t_k, t_k + h] the auxiliary states move with their inputs held at t_k, exactly:

    xi_n' = -k_n xi_n + g_n iota_c (v_k - v_c)
    xi_i' = -k_i xi_i + g_i xi_{i+1}                      i = 2..n-1

Pure Python; the state (xi, the last command sent and its time) is explicit.
"""

from __future__ import annotations

import math

from .limits import ActuatorLimiter

__all__ = ["ActuatorCompensation"]


class ActuatorCompensation:
    """Limiter and auxiliary states of a controller of order n (module docstring).

    Parameters
    ----------
    params : ControllerParameters
        With ``limits_known`` true.
    """

    def __init__(self, params) -> None:
        self.params = params
        n = params.order
        self.xi = [0.0] * (n - 1)
        self.limiter = ActuatorLimiter(params.v_min, params.v_max, params.v_rate_max or None)
        # its memory (v_{k-1}, t_{k-1}) is the command sent, committed at advance
        self.pending: tuple[float, float, float] | None = None  # (v_k, t_k, v_k - v_c) of the last evaluation
        self._coefficients: dict[float, tuple[list[float], list[float]]] = {}

    def limit(self, v_c: float, t: float) -> float:
        """The command sent at ``t`` for the law's ``v_c`` (held until :meth:`advance` commits it)."""
        v = self.limiter.preview(v_c, t)
        self.pending = (v, t, v - v_c)
        return v

    def advance(self, h: float) -> None:
        """Commit the last command sent and move xi over ``h`` (exact, inputs held)."""
        if self.pending is None:
            return
        v, t, deficit = self.pending
        p = self.params
        n = p.order
        E, F = self._steps(h)
        xi = self.xi
        drive = [p.g[i] * xi[i] for i in range(1, n - 1)] + [p.g[n - 1] * p.iota_c * deficit]
        self.xi = [E[j] * xi[j] + F[j] * drive[j] for j in range(n - 1)]
        self.limiter.memory = (v, float(t))
        self.pending = None

    def _steps(self, h: float) -> tuple[list[float], list[float]]:
        coefficients = self._coefficients.get(h)
        if coefficients is None:
            k = self.params.k[1:]
            coefficients = self._coefficients[h] = ([math.exp(-ki * h) for ki in k],
                                                    [-math.expm1(-ki * h) / ki for ki in k])
        return coefficients

    def get_state(self) -> dict:
        """JSON-friendly copy of the state."""
        sent = self.limiter.memory
        return {"xi": list(self.xi), "sent": None if sent is None else list(sent),
                "pending": None if self.pending is None else list(self.pending)}

    def set_state(self, state: dict) -> None:
        """Restore :meth:`get_state` output."""
        xi = [float(v) for v in state["xi"]]
        if len(xi) != self.params.order - 1:
            raise ValueError(f"controller state must hold {self.params.order - 1} auxiliary states xi")
        self.xi = xi
        sent = state["sent"]
        self.limiter.memory = None if sent is None else (float(sent[0]), float(sent[1]))
        pending = state["pending"]
        self.pending = None if pending is None else (float(pending[0]), float(pending[1]), float(pending[2]))
