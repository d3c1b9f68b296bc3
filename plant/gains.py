"""Input gains g_i of eq. (1) at run time: the controllability check.

A plant with input gains, ``x_i' = f_i + g_i x_{i+1} + tau_i`` and ``x_n' = f_n + g_n aleph + tau_n``,
is controllable only while no g_i is zero. The check, made by the generated RK4 step
(:func:`pptc.plant.codegen.advance_source`):

- at the start t0 each g_i(t0, x0) must be non-zero; its sign there is the reference
  (:func:`gain_signs`; exactly 0 is an initialization error, ``ValueError``);
- at the start of every RK4 substep, each g_i that is not the number 1 is evaluated at the
  substep's (t, x) (the value the substep's first stage uses); one that is 0 or has the other
  sign than at t0 ends the step with :class:`ControllabilityLoss`, naming the gain, the time and
  the state. The state stays that of the communication step's start.

Inside a substep (the RK4 stages) the gains are not checked: a sign change and back within one
substep passes unseen. A gain that is NaN is not reported here; the state then becomes non-finite
and the step fails as such.
"""

from __future__ import annotations

__all__ = ["ControllabilityLoss", "controllability_lost", "gain_signs"]


class ControllabilityLoss(ValueError):
    """An input gain g_i reached 0 or changed sign during a run (``gain``: its index i, from 1)."""

    def __init__(self, gain: int, value: float, t: float, x) -> None:
        self.gain, self.value, self.t, self.x = gain, value, t, list(x)
        states = ", ".join(f"x{i} = {xi:.9g}" for i, xi in enumerate(self.x, start=1))
        super().__init__(f"controllability lost: input gain g_{gain} = {value:.6g} at t = {t:.9g} s "
                         f"({states}) reached 0 or changed sign since the start")


def controllability_lost(gain: int, value: float, t: float, x) -> None:
    """Raise :class:`ControllabilityLoss` (called by the generated code, which has no ``raise`` of its own)."""
    raise ControllabilityLoss(gain, value, t, x)


def gain_signs(gains, t0: float, x0) -> tuple[float, ...]:
    """The sign (+1.0 or -1.0) of each g_i at (``t0``, ``x0``); ``gains(t, x) -> list``.

    Raises
    ------
    ValueError
        If a g_i is 0 or not finite there (naming it, the time and the state).
    """
    try:
        values = gains(t0, list(x0))
    except (ArithmeticError, ValueError) as exc:    # a division by zero, a math domain error
        raise ValueError(f"input gains cannot be evaluated at the start t = {t0:.9g} s (x = {list(x0)}): "
                         f"{type(exc).__name__}: {exc}") from None
    for i, value in enumerate(values, start=1):
        if not (value > 0.0 or value < 0.0) or abs(value) == float("inf"):
            states = ", ".join(f"x{j} = {xj:.9g}" for j, xj in enumerate(x0, start=1))
            raise ValueError(f"input gain g_{i} = {value} at the start t = {t0:.9g} s ({states}): every g_i must "
                             f"be non-zero and finite at the start (the plant is not controllable there)")
    return tuple(1.0 if value > 0.0 else -1.0 for value in values)
