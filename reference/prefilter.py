"""The smoothing prefilter and the reference generator (signal, then filter).

The prefilter is the second-order low-pass

    yf'' + 2 zeta wn yf' + wn^2 yf = wn^2 r(t),

with natural frequency ``wn`` (rad/s) and damping ``zeta``; unit static gain, so it follows a
constant r exactly. ``wn = 0`` means no filter: y_r = r. The state (yf, yf') is explicit,
starts at rest on the signal, (yf, yf') = (r(t0), 0), and is advanced over a communication step
h with the classical fourth-order Runge-Kutta method on n = ceil(h / hmax) equal substeps of
length h / n, where

    hmax = min(max_substep, 0.05 / wn)          (max_substep = 1e-3 s by default)

so that wn times the substep is at most 0.05 (RK4's stability limit is 2.78). Measured against
the analytic step response (``tests/test_reference.py``, h = 1 ms): the error in yf and in
yf'/wn is below 1e-7 of the step's height for any wn (6e-8 at wn hs = 0.05, the worst case),
below 1e-9 for wn <= 20 rad/s and about 1e-11 for wn <= 5 rad/s. r is evaluated at the RK4 stage times, the last one as the left
limit r((t + hs)-): a jump on a substep boundary (a step at a communication point) is integrated
exactly, a jump inside a substep costs an error of first order in the substep.
"""

from __future__ import annotations

import math

from .signals import SIGNALS, make_signal

__all__ = ["DEFAULT_MAX_SUBSTEP", "Prefilter", "ReferenceGenerator", "substeps_for"]

DEFAULT_MAX_SUBSTEP = 1e-3
"""Default bound on the RK4 substep, in s."""


def substeps_for(h: float, hmax: float) -> int:
    """Number of equal substeps of length <= ``hmax`` covering ``h`` (1e-9 relative slack)."""
    if not h > 0:
        raise ValueError(f"communication step h must be > 0, got {h}")
    n = h / hmax * (1.0 - 1e-9)
    if not n <= MAX_SUBSTEPS:
        raise ValueError(f"prefilter substep {hmax!r} s (min of max_substep and 0.05 / wn) gives {n:.3g} RK4 substeps "
                         f"per step of {h!r} s; at most {MAX_SUBSTEPS}: raise max_substep or lower wn")
    return max(1, math.ceil(n))


MAX_SUBSTEPS = 10_000
"""Most RK4 substeps of the prefilter in one communication step: ``wn = 1e9`` or ``max_substep =
1e-300`` would never return otherwise."""


class Prefilter:
    """yf'' + 2 zeta wn yf' + wn^2 yf = wn^2 r(t), integrated with RK4 substeps.

    Parameters
    ----------
    wn : float
        Natural frequency in rad/s (> 0; ``wn = 0`` is handled by :class:`ReferenceGenerator`
        as no filter).
    zeta : float
        Damping (>= 0); 1 is critical damping (no overshoot on a step).
    max_substep : float
        Bound on the RK4 substep in s (> 0); the substep is also at most 0.05 / wn.
    """

    __slots__ = ("wn", "zeta", "max_substep", "hmax", "_a", "_b")

    def __init__(self, wn: float, zeta: float, max_substep: float = DEFAULT_MAX_SUBSTEP) -> None:
        for name, value, ok in (("wn", wn, wn > 0), ("zeta", zeta, zeta >= 0), ("max_substep", max_substep,
                                                                                 max_substep > 0)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                raise ValueError(f"prefilter parameter {name} must be a finite number "
                                 f"{'> 0' if name != 'zeta' else '>= 0'}, got {value!r}")
        self.wn, self.zeta, self.max_substep = float(wn), float(zeta), float(max_substep)
        self.hmax = min(self.max_substep, 0.05 / self.wn)
        self._a, self._b = self.wn * self.wn, 2.0 * self.zeta * self.wn

    def advance(self, signal, t0: float, y: float, yd: float, h: float) -> tuple[float, float]:
        """(yf, yf') at ``t0 + h`` from (y, yd) at ``t0``, driven by ``signal`` (``value``, ``left``).

        Substep times are ``t0 + j * (h / n)`` from an integer counter. On each substep
        [t, t + hs] the stages use r(t), r(t + hs/2) and the left limit r((t + hs)-).
        """
        n = substeps_for(h, self.hmax)
        hs = h / n
        half = 0.5 * hs
        a, b = self._a, self._b
        r, r_left = signal.value, signal.left
        for j in range(n):
            t = t0 + j * hs
            r0, rm, r1 = r(t), r(t + half), r_left(t + hs)
            k1y, k1d = yd, a * (r0 - y) - b * yd
            y2, d2 = y + half * k1y, yd + half * k1d
            k2y, k2d = d2, a * (rm - y2) - b * d2
            y3, d3 = y + half * k2y, yd + half * k2d
            k3y, k3d = d3, a * (rm - y3) - b * d3
            y4, d4 = y + hs * k3y, yd + hs * k3d
            k4y, k4d = d4, a * (r1 - y4) - b * d4
            y = y + hs / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            yd = yd + hs / 6.0 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d)
        return y, yd


class ReferenceGenerator:
    """A reference signal followed by the optional prefilter; the state is (time, yf, yf').

    Parameters
    ----------
    signal : object
        A signal of :mod:`pptc.reference.signals` (``value(t)``, ``derivative(t)``).
    wn : float
        Prefilter natural frequency in rad/s (>= 0); 0 means no filter.
    zeta : float
        Prefilter damping (>= 0).
    t0 : float
        Start time; the filter starts at rest on the signal, (yf, yf') = (r(t0), 0).
    max_substep : float
        Bound on the prefilter's RK4 substep in s (> 0).

    Examples
    --------
    >>> from pptc.reference import ReferenceGenerator, Step
    >>> g = ReferenceGenerator(Step(1.0, 0.0), wn=2.0, zeta=1.0)
    >>> g.yr, g.yr_raw
    (1.0, 1.0)
    """

    __slots__ = ("signal", "wn", "zeta", "filter", "time", "yf", "yfd")

    def __init__(self, signal, wn: float = 0.0, zeta: float = 1.0, t0: float = 0.0,
                 max_substep: float = DEFAULT_MAX_SUBSTEP) -> None:
        if not (isinstance(wn, (int, float)) and math.isfinite(wn) and wn >= 0):
            raise ValueError(f"prefilter parameter wn must be a finite number >= 0 (0: no filter), got {wn!r}")
        self.signal = signal
        self.wn, self.zeta = float(wn), float(zeta)
        self.filter = Prefilter(wn, zeta, max_substep) if wn > 0 else None
        if self.filter is None and not (isinstance(zeta, (int, float)) and math.isfinite(zeta) and zeta >= 0):
            raise ValueError(f"prefilter parameter zeta must be a finite number >= 0, got {zeta!r}")
        if self.filter is None and not (isinstance(max_substep, (int, float)) and math.isfinite(max_substep)
                                        and max_substep > 0):
            raise ValueError(f"prefilter parameter max_substep must be a finite number > 0, got {max_substep!r}")
        self.time = float(t0)
        self.yf, self.yfd = signal.value(self.time), 0.0

    @classmethod
    def from_parameters(cls, signal: int, t0: float = 0.0, table=None, wn: float = 0.0, zeta: float = 1.0,
                        max_substep: float = DEFAULT_MAX_SUBSTEP, **signal_parameters):
        """Build from the FMU's parameters: ``signal`` is an index into :data:`~pptc.reference.signals.SIGNALS`."""
        if isinstance(signal, bool) or signal not in range(len(SIGNALS)):
            options = ", ".join(f"{i} = {name}" for i, name in enumerate(SIGNALS))
            raise ValueError(f"parameter signal must be one of {options}; got {signal!r}")
        return cls(make_signal(SIGNALS[signal], table=table, **signal_parameters), wn, zeta, t0, max_substep)

    @property
    def yr_raw(self) -> float:
        """The unfiltered signal r at the current time."""
        return self.signal.value(self.time)

    @property
    def yr(self) -> float:
        """The reference y_r at the current time: yf, or r without the filter."""
        return self.yf if self.filter is not None else self.signal.value(self.time)

    @property
    def yr_dot(self) -> float:
        """dy_r/dt at the current time: yf', or r's right-hand derivative without the filter."""
        return self.yfd if self.filter is not None else self.signal.derivative(self.time)

    def advance(self, t0: float, h: float) -> None:
        """Advance from ``t0`` (the communication point) to ``t0 + h``."""
        if self.filter is not None:
            self.yf, self.yfd = self.filter.advance(self.signal, t0, self.yf, self.yfd, h)
        else:
            self.yf = self.signal.value(t0 + h)
        self.time = t0 + h

    def get_state(self) -> dict:
        """The state as plain floats: ``{"time", "yf", "yfd"}`` (JSON-serializable, exact)."""
        return {"time": self.time, "yf": self.yf, "yfd": self.yfd}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state`."""
        self.time, self.yf, self.yfd = float(state["time"]), float(state["yf"]), float(state["yfd"])
