"""The plant as a sampled-data component: model + hysteresis + explicit state.

This is the object the plant FMU wraps. Its state is
``(t, x, v, aleph)``, with actuator limits also the limiter's memory, with input gains also
the gains' signs at the start; nothing else is remembered between calls.

Semantics per communication step (docs/equations.md, section 6):

1. :meth:`HystereticPlant.set_input` - the new held input v_k, after the actuator limits if
   any (:mod:`pptc.plant.limits`), moves the hysteresis memory: aleph jumps by the exact
   formula (direct feedthrough v -> aleph);
2. :meth:`HystereticPlant.step` - x is integrated over [t_k, t_k + h] with
   aleph constant (with input gains, checking them: :mod:`pptc.plant.gains`).
"""

from __future__ import annotations

import math
from typing import Sequence

from .gains import gain_signs
from .hysteresis import BacklashHysteresis, backlash_move
from .integrate import rk4_advance, substeps_for
from .limits import ActuatorLimiter
from .models import StrictFeedbackModel

__all__ = ["HystereticPlant"]


class HystereticPlant:
    """Strict-feedback plant driven through backlash-like hysteresis.

    Parameters
    ----------
    model : StrictFeedbackModel
        The vector field (eq. 1).
    hysteresis : BacklashHysteresis
        Actuator hysteresis (eq. 2) with its initial memory.
    x0 : sequence of float, optional
        Initial state (default zeros).
    t0 : float
        Initial time.
    max_substep : float, optional
        Longest RK4 substep; the model's ``max_substep`` by default.
    limiter : ActuatorLimiter, optional
        Range and rate limits on v before the hysteresis; by default those of the model's
        description (``model.limits``), none without.
    signs : sequence of float, optional
        With input gains: the signs of g_1..g_n the run started with (restoring a state); by
        default those at (``t0``, ``x0``), where every g_i must be non-zero (``ValueError``).
    """

    def __init__(
        self,
        model: StrictFeedbackModel,
        hysteresis: BacklashHysteresis | None = None,
        x0: Sequence[float] | None = None,
        t0: float = 0.0,
        max_substep: float | None = None,
        limiter: ActuatorLimiter | None = None,
        signs: Sequence[float] | None = None,
    ) -> None:
        self.model = model
        self.hysteresis = hysteresis if hysteresis is not None else BacklashHysteresis()
        n = model.order
        x = [0.0] * n if x0 is None else [float(xi) for xi in x0]
        if len(x) != n:
            raise ValueError(f"parameter x0 must have {n} entries for {model.name}, got {len(x)}")
        for i, xi in enumerate(x, start=1):
            if not math.isfinite(xi):
                raise ValueError(f"parameter x0[{i}] (x{i}(0)) must be finite, got {xi}")
        self.max_substep = model.max_substep if max_substep is None else float(max_substep)
        if not self.max_substep > 0:
            raise ValueError(f"parameter max_substep must be > 0, got {self.max_substep}")
        self.x = x
        self.t = float(t0)
        self._substeps: dict[float, int] = {}
        if limiter is None and getattr(model, "limits", None):
            limiter = ActuatorLimiter(**model.limits)
        self.limiter = limiter
        self.gain_signs = None
        """Signs of g_1..g_n at the start (None without input gains)."""
        self._advance = getattr(model, "advance", None)
        if getattr(model, "gains", None) is not None:
            self.gain_signs = tuple(signs) if signs is not None else gain_signs(model.gains, self.t, x)
            self._advance = model.checked_advance(self.gain_signs)

    @property
    def order(self) -> int:
        return self.model.order

    @property
    def aleph(self) -> float:
        return self.hysteresis.aleph

    @property
    def y(self) -> float:
        return self.x[0]

    def applied_for(self, v: float) -> float:
        """The value of ``v`` the hysteresis would get now (after the actuator limits), without committing."""
        return v if self.limiter is None else self.limiter.preview(v, self.t)

    def aleph_for(self, v: float) -> float:
        """aleph that holding ``v`` would give, without committing the move."""
        h = self.hysteresis
        if self.limiter is not None:
            v = self.limiter.preview(v, self.t)
        return backlash_move(h.v, h.aleph, v, h.params)

    def set_input(self, v: float) -> float:
        """Hold a new input ``v``: after the actuator limits, if any, aleph jumps by the exact update.
        Returns aleph.

        The limits take the plant's time :attr:`t` as the point's time t_k (the start, then ``t + h``
        of the step before), as :meth:`applied_for` and :meth:`aleph_for` do: what they preview is
        what is applied."""
        if self.limiter is not None:
            v = self.limiter.apply(v, self.t)
        return self.hysteresis.move(v)

    def step(self, t: float, h: float) -> list[float]:
        """Integrate x from ``t`` to ``t + h`` with aleph held; returns the new x."""
        substeps = self._substeps.get(h)
        if substeps is None:
            substeps = self._substeps[h] = substeps_for(h, self.max_substep)
        advance = self._advance
        if advance is not None:     # the model's RK4 with its right-hand side written in (bit-identical)
            self.x = advance(t, self.x, self.hysteresis.aleph, h, substeps)
        else:
            self.x = rk4_advance(self.model.rhs, t, self.x, self.hysteresis.aleph, h, substeps)
        self.t = t + h
        return self.x

    def get_state(self) -> dict:
        """A copy of every internal state: ``{"t", "x", "v", "aleph"}`` (floats; ``x`` a list), with actuator
        limits also ``"limiter"`` (the limiter's memory, None or ``[applied, t]``), with input gains also
        ``"gain_signs"``."""
        state = {"t": self.t, "x": list(self.x), "v": self.hysteresis.v, "aleph": self.hysteresis.aleph}
        if self.limiter is not None:
            state["limiter"] = None if self.limiter.memory is None else list(self.limiter.memory)
        if self.gain_signs is not None:
            state["gain_signs"] = list(self.gain_signs)
        return state

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state`."""
        x = [float(xi) for xi in state["x"]]
        if len(x) != self.order:
            raise ValueError(f"state x must have {self.order} entries, got {len(x)}")
        self.t = float(state["t"])
        self.x = x
        self.hysteresis.memory = (state["v"], state["aleph"])
        if self.limiter is not None:
            memory = state.get("limiter")
            self.limiter.memory = None if memory is None else (float(memory[0]), float(memory[1]))
        if self.gain_signs is not None and "gain_signs" in state:
            self.gain_signs = tuple(float(s) for s in state["gain_signs"])
            self._advance = self.model.checked_advance(self.gain_signs)
