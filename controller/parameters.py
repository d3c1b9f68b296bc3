"""Validated controller parameters and the paper's presets (Table 1, docs/equations.md, sections 3-5, 8)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from .checks import finite, integer_at_least, positive

__all__ = ["ControllerParameters", "PRESETS", "preset", "generic_parameters", "GENERIC_GAIN", "GENERIC_RATE",
           "APPROXIMATORS", "BANDS"]

APPROXIMATORS = ("mtn", "rbf")
"""Approximator choices: 0 = "mtn" (eq. 6), 1 = "rbf" (docs/equations.md, section 8)."""

BANDS = ("symmetric", "asymmetric")
"""Band choices: 0 = "symmetric" (-1/2, 1/2), 1 = "asymmetric" (eqs. 11-12 with delta)."""


def _tuple(name: str, values: Any, n: int, element) -> tuple[float, ...]:
    """``values`` as n floats, each checked by ``element(name_i, value)``; ValueError naming the parameter."""
    try:
        vals = tuple(values)
    except TypeError:
        raise ValueError(f"controller parameter {name} must be a list of {n} numbers, got {values!r}") from None
    if len(vals) != n:
        raise ValueError(f"controller parameter {name} must have {n} entries (one per order), got {len(vals)}")
    return tuple(element(f"{name}{i}", v) for i, v in enumerate(vals, start=1))


def _positive_tuple(name: str, values: Any, n: int) -> tuple[float, ...]:
    return _tuple(name, values, n, positive)


def _non_zero(name: str, value) -> float:
    """A known input gain: finite and non-zero (either sign)."""
    if finite(name, value) == 0:
        raise ValueError(f"controller parameter {name} (known input gain) must be non-zero, got {value!r}")
    return float(value)


def _gain_tuple(values: Any, n: int) -> tuple[float, ...]:
    """The known input gains g_1..g_n: n finite, non-zero numbers (either sign)."""
    return _tuple("g", values, n, _non_zero)


def _check_actuator(p) -> None:
    """The actuator's limits: finite, v_min < v_max, v_rate_max >= 0 (0: no rate limit)."""
    for name in ("limits_known", "cross_terms"):
        if not isinstance(getattr(p, name), bool):
            raise ValueError(f"controller parameter {name} must be true or false, got {getattr(p, name)!r}")
    for name in ("v_min", "v_max", "v_rate_max"):
        finite(name, getattr(p, name))
    if not p.v_min < p.v_max:
        raise ValueError(f"controller parameter v_max must be > v_min, got v_min = {p.v_min}, v_max = {p.v_max}")
    if p.v_rate_max < 0:
        raise ValueError(f"controller parameter v_rate_max must be >= 0 (0: no rate limit), got {p.v_rate_max}")


@dataclass(frozen=True)
class ControllerParameters:
    """Everything the MTN-PPTC law needs (docs/equations.md, sections 3-6, 8).

    Parameters
    ----------
    k, r, sigma : tuple of float
        Gains k_i, adaptation rates r_i and leakages sigma_i, one per order (all > 0).
    m : int
        MTN order in every step (>= 1); default 3 (docs/equations.md, section 4).
    w1, w2, w3 : float
        Performance function omega(t) = w1 exp(-w3 t) + w2 (> 0).
    iota_c : float
        The designer's nominal hysteresis slope iota (> 0).
    yr_amplitude, yr_frequency, yr_phase, yr_offset : float
        The reference y_r(t) = yr_amplitude sin(yr_frequency t + yr_phase) + yr_offset
        (yr_frequency in rad/s).
    approximator : str
        "mtn" or "rbf".
    rbf_centres : tuple of int
        RBF grid: centres per input in network i (n entries, each >= 2).
    rbf_half_widths : tuple of float
        RBF grid half-width per input variable zeta1, z2, .., zn (n entries > 0).
    band : str
        "symmetric" (default) or "asymmetric".
    delta : float
        The short side of the asymmetric band (> 0).
    violation_fraction : float
        A bound violation is declared at |e1| >= violation_fraction * edge (0 < f <= 1).
    limits_known : bool
        The controller knows the actuator's limits and compensates them (docs/equations.md,
        section 10): its command stays within ``v_min``..``v_max`` and the rate ``v_rate_max``,
        and an auxiliary system keeps the design's errors and the estimates from winding up.
        False (default): the paper's law.
    v_min, v_max : float
        The actuator's range (v_min < v_max), used when ``limits_known``.
    v_rate_max : float
        The actuator's largest rate of change, per second (> 0), or 0: no rate limit.
    g : tuple of float
        The plant's known input gains g_1..g_n (non-zero, finite; default all 1, the paper's
        law): every virtual control and v are divided by theirs (docs/equations.md, section 9).
    cross_terms : bool
        Add backstepping's cross term of the step before to every virtual control after the first
        and to v: -g_1 Ybar zeta1 in g_2 alpha_2, -g_{i-1} z_{i-1} in g_i alpha_i and in g_n iota_c v
        (docs/equations.md, section 9). False (default): the paper's law, which has none.
    """

    # sigma, rbf_centres and rbf_half_widths: None (not given) is replaced in __post_init__ by the
    # default of the order, so every instance holds a tuple: the annotation says so, the default is
    # the sentinel
    k: tuple[float, ...]
    r: tuple[float, ...]
    sigma: tuple[float, ...] = None             # type: ignore[assignment]
    m: int = 3
    w1: float = 0.3
    w2: float = 0.05
    w3: float = 0.1
    iota_c: float = 3.1635
    yr_amplitude: float = 0.35
    yr_frequency: float = 1.0
    yr_phase: float = 0.0
    yr_offset: float = 0.0
    approximator: str = "mtn"
    rbf_centres: tuple[int, ...] = None         # type: ignore[assignment]
    rbf_half_widths: tuple[float, ...] = None   # type: ignore[assignment]
    band: str = "symmetric"
    delta: float = 0.5
    violation_fraction: float = 0.999
    theta0: tuple[tuple[float, ...], ...] | None = field(default=None, repr=False)
    g: tuple[float, ...] = None                 # type: ignore[assignment]
    limits_known: bool = False
    v_min: float = -1.0
    v_max: float = 1.0
    v_rate_max: float = 0.0
    cross_terms: bool = False

    def __post_init__(self) -> None:
        try:
            n = len(self.k)
        except TypeError:
            raise ValueError(f"controller parameter k must be a list of gains, got {self.k!r}") from None
        if n < 2:
            raise ValueError(f"controller parameter k must have at least 2 entries (order n >= 2), got {n}")
        set_ = object.__setattr__
        set_(self, "k", _positive_tuple("k", self.k, n))
        set_(self, "r", _positive_tuple("r", self.r, n))
        set_(self, "sigma", _positive_tuple("sigma", (0.1,) * n if self.sigma is None else self.sigma, n))
        set_(self, "g", _gain_tuple((1.0,) * n if self.g is None else self.g, n))
        _check_actuator(self)
        integer_at_least("m (MTN order)", self.m, 1)
        for name in ("w1", "w2", "w3", "iota_c", "delta"):
            positive(name, getattr(self, name))
        for name in ("yr_amplitude", "yr_frequency", "yr_phase", "yr_offset"):
            finite(name, getattr(self, name))
        if self.approximator not in APPROXIMATORS:
            raise ValueError(f"controller parameter approximator must be one of {APPROXIMATORS}, got {self.approximator!r}")
        if self.band not in BANDS:
            raise ValueError(f"controller parameter band must be one of {BANDS}, got {self.band!r}")
        f = self.violation_fraction
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not 0.0 < f <= 1.0:
            raise ValueError(f"controller parameter violation_fraction must be in (0, 1], got {f!r}")
        centres = (5,) * n if self.rbf_centres is None else tuple(self.rbf_centres)
        if len(centres) != n:
            raise ValueError(f"controller parameter rbf_centres must have {n} entries (one per network), got {len(centres)}")
        for i, c in enumerate(centres, start=1):
            if isinstance(c, bool) or not isinstance(c, int) or c < 2:
                raise ValueError(f"controller parameter rbf_centres{i} must be an integer >= 2, got {c!r}")
        set_(self, "rbf_centres", centres)
        set_(self, "rbf_half_widths", _positive_tuple(
            "rbf_half_width", (1.0,) * n if self.rbf_half_widths is None else self.rbf_half_widths, n))
        _bounded_basis(self, n)
        if self.theta0 is not None:
            if len(self.theta0) != n:
                raise ValueError(f"controller parameter theta0 must have {n} vectors, got {len(self.theta0)}")
            set_(self, "theta0", tuple(tuple(float(v) for v in th) for th in self.theta0))

    @property
    def weights(self) -> int:
        """Number of adaptive weights over the n subsystems: sum of C(i + m, m) - 1 (MTN, eq. 6, on
        x1..xi) or of centres_i ** i (RBF grid), i = 1..n."""
        return _weights(self, self.order)

    @property
    def order(self) -> int:
        """The plant order n this controller is designed for."""
        return len(self.k)

    def replace(self, **changes: Any) -> "ControllerParameters":
        """A validated copy with some parameters changed; unknown names raise TypeError."""
        known = {f.name for f in fields(self)}
        for name in changes:
            if name not in known:
                raise TypeError(f"unknown controller parameter {name!r}")
        return replace(self, **changes)


GENERIC_GAIN = 2.0
"""Default gain k_i of every step, for every order: the paper's Example 2 gain (Table 1)."""

GENERIC_RATE = 1.0
"""Default adaptation rate r_i of every step, for every order: the paper's r_1 (Table 1)."""


def generic_parameters(order: int) -> ControllerParameters:
    """The defaults of the built-in controller FMU of order ``order``: the same for every order.

    k_i = :data:`GENERIC_GAIN`, r_i = :data:`GENERIC_RATE`, and the
    :class:`ControllerParameters` defaults for the rest (sigma_i 0.1, m 3, omega(t) =
    0.3 exp(-0.1 t) + 0.05, iota_c 3.1635, y_r = 0.35 sin t, the symmetric band).
    A starting point to tune from, not a design for any particular plant.

    >>> generic_parameters(4).k
    (2.0, 2.0, 2.0, 2.0)
    """
    if isinstance(order, bool) or not isinstance(order, int) or order < 2:
        raise ValueError(f"controller order must be an integer >= 2, got {order!r}")
    return ControllerParameters(k=(GENERIC_GAIN,) * order, r=(GENERIC_RATE,) * order)


PRESETS: dict[str, dict[str, Any]] = {
    # Table 1 and docs/equations.md, section 8 (RBF grid that works on Example 1).
    "example1": dict(k=(50.0, 10.0, 25.0), r=(1.0, 1.2, 2.0), yr_amplitude=0.35,
                     rbf_centres=(7, 5, 5), rbf_half_widths=(1.0, 0.2, 1.0)),
    # Table 1. The RBF grid follows Example 1's first two networks (the RBF variant
    # leaves the band on Example 2 with the paper's gains, docs/equations.md, section 8).
    "example2": dict(k=(2.0, 2.0), r=(1.0, 1.2), yr_amplitude=0.4,
                     rbf_centres=(7, 5), rbf_half_widths=(1.0, 0.2)),
}
"""Controller settings of the paper's examples, for the in-process oracles; everything else takes the
defaults. The example scenarios set the same values on the generic FMUs (tested)."""


def preset(name: str, **overrides: Any) -> ControllerParameters:
    """Controller parameters of a paper example, with optional overrides.

    >>> preset("example2").k
    (2.0, 2.0)
    """
    try:
        base = PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown controller preset {name!r}; known presets: {', '.join(sorted(PRESETS))}") from None
    known = {f.name for f in fields(ControllerParameters)}
    for key in overrides:
        if key not in known:
            raise TypeError(f"unknown controller parameter {key!r}")
    return ControllerParameters(**{**base, **overrides})


MAX_WEIGHTS = 20_000
"""Most adaptive weights a controller may have in all: each is evaluated and updated at every
step, so the basis size sets a step's work and memory (``m = 200`` reached 5.7 GB before
a MemoryError). Order 8 with m = 3 has 486; the bound leaves room for m = 5 at n = 8
(2,994) and RBF grids up to 5 centres at n = 6 (19,530)."""


def _weights(p: "ControllerParameters", n: int) -> int:
    if p.approximator == "rbf":
        return sum(p.rbf_centres[i - 1] ** i for i in range(1, n + 1))
    return sum(math.comb(i + p.m, p.m) - 1 for i in range(1, n + 1))


def _bounded_basis(p: "ControllerParameters", n: int) -> None:
    """The weights of ``p`` are at most :data:`MAX_WEIGHTS` (checked before anything is built)."""
    count = _weights(p, n)
    if count > MAX_WEIGHTS:
        what = (f"rbf_centres = {list(p.rbf_centres)}" if p.approximator == "rbf" else f"m (MTN order) = {p.m}")
        raise ValueError(f"controller parameter {what} gives {count} adaptive weights for order {n}; at most "
                         f"{MAX_WEIGHTS} (each is evaluated at every step)")

