"""The MTN-PPTC backstepping law and adaptive laws for any order n >= 2.

Spec section 5 (paper eqs. 23, 30, 36, 46, 52, 61, 69)::

    z1 = e1,  z_i = x_i - alpha_{i-1}                          i = 2..n
    alpha1  = (-(k1 zeta1 + theta1^T P(s1)) / Ybar + (omega'/omega) e1) / g1
    alpha_i = (-k_i z_i - theta_i^T P(s_i)) / g_i              i = 2..n-1
    v       = (-k_n z_n - theta_n^T P(s_n)) / (iota_c g_n)
    theta1' = r1 zeta1 P(s1) - sigma1 theta1
    theta_i' = r_i z_i P(s_i) - sigma_i theta_i                i = 2..n

with network inputs s_i = (zeta1, z2, .., z_i) and g_i the known input gains (all 1 in the paper,
which is then this law to the bit: x / 1.0 and iota_c * 1.0 are exact; docs/equations.md, section 9). The regressor g_i is the
first term of theta_i'. Over a communication step with g held (docs/equations.md, section 6)
theta has the exact update ``theta(t+h) = E theta + (1 - E)/sigma g`` with
``E = exp(-sigma h)``: see :meth:`PPTCLaw.theta_step`.

:class:`PPTCLaw` is stateless: everything it returns is a function of
``(t, x, theta)``. It accepts ``fn=cmath`` to be differentiated by complex step.
"""

from __future__ import annotations

import math
from operator import mul
from typing import TYPE_CHECKING, Sequence

from .basis import MTNBasis, RBFBasis
from .errors import BoundViolation
from .parameters import ControllerParameters
from .performance import Band, PerformanceFunction
from .trajectory import SineTrajectory

if TYPE_CHECKING:           # for the annotations only: the law itself is plain Python
    import numpy as np

__all__ = ["PPTCLaw", "LawOutput", "make_bases"]


def make_bases(p: ControllerParameters) -> list:
    """One basis per backstepping step; network i takes i inputs."""
    if p.approximator == "mtn":
        return [MTNBasis(i, p.m) for i in range(1, p.order + 1)]
    return [RBFBasis((p.rbf_centres[i - 1],) * i, p.rbf_half_widths[:i]) for i in range(1, p.order + 1)]


class LawOutput:
    """Everything computed at one evaluation of the law.

    Attributes
    ----------
    v : float
        The control command (eq. 69).
    yr, e1, zeta1, omega : float
        Reference, tracking error, transformed error, funnel width.
    z : list
        z1 .. zn (z1 = e1).
    alpha : list
        Virtual controls alpha_1 .. alpha_{n-1}.
    g : list of list
        Regressors g_i (r_i zeta1 P or r_i z_i P).
    ratio : float
        |e1| over the band edge on its side.
    """

    __slots__ = ("v", "yr", "e1", "zeta1", "omega", "z", "alpha", "g", "ratio")

    def __init__(self, v, yr, e1, zeta1, omega, z, alpha, g, ratio):
        self.v, self.yr, self.e1, self.zeta1, self.omega = v, yr, e1, zeta1, omega
        self.z, self.alpha, self.g, self.ratio = z, alpha, g, ratio


class PPTCLaw:
    """The control and adaptive laws of docs/equations.md, section 5 for a given band.

    Parameters
    ----------
    params : ControllerParameters
    band : Band
        The resolved band (the asymmetric one depends on e1(0)).
    """

    def __init__(self, params: ControllerParameters, band: Band) -> None:
        self.params = params
        self.band = band
        self.perf = PerformanceFunction(params.w1, params.w2, params.w3)
        self.ref = SineTrajectory(params.yr_amplitude, params.yr_frequency, params.yr_phase, params.yr_offset)
        self.bases = make_bases(params)
        self.sizes = [b.size for b in self.bases]
        self._k = params.k
        self._r = params.r
        self._step_cache: dict[float, tuple[list[float], list[float]]] = {}

    def evaluate(self, t, x: Sequence | np.ndarray, thetas: Sequence[Sequence | np.ndarray], fn=math,
                 check: bool = True, yr=None, xi=None) -> LawOutput:
        """Evaluate the law at ``(t, x, theta)``.

        Parameters
        ----------
        t : float or complex
        x, thetas : sequence, sequence of sequences
            Plant state x1..xn; the n weight vectors (lists or arrays).
        fn : module
            ``math`` (default) or ``cmath`` for complex-step differentiation.
        check : bool
            Raise :class:`BoundViolation` if |e1| >= violation_fraction * edge
            (checked on the real part, before tan() could wrap).
        yr : float, optional
            The reference y_r(t) from outside; the internal sine if omitted.
        xi : sequence, optional
            The actuator compensation's states xi_2..xi_n (docs/equations.md, section 10): z_i is
            then the compensated x_i - alpha_{i-1} - xi_i, and v the command before the limits.

        Raises
        ------
        BoundViolation
        """
        p = self.params
        k, r, gain, n = self._k, self._r, p.g, p.order
        omega = self.perf.omega(t, fn)
        if yr is None:
            yr = self.ref(t, fn)
        e1 = x[0] - yr
        e1r, omr = e1.real, omega.real
        ratio = self.band.ratio(e1r, omr)
        if check and ratio >= p.violation_fraction:
            lo, hi = self.band.edges(omr)
            raise BoundViolation(float(t.real), float(e1r), hi if e1r >= 0 else lo, ratio, p.violation_fraction)
        zeta1, ybar = self.band.transform(e1, omega, fn)
        s = [zeta1]
        P = self.bases[0](s)
        alpha = (-(k[0] * zeta1 + sum(map(mul, thetas[0], P))) / ybar + (self.perf.omega_dot(t, fn) / omega) * e1) \
            / gain[0]
        c = r[0] * zeta1
        g = [[c * p for p in P]]
        z = [e1]
        alphas = [alpha]
        v = 0.0
        for i in range(1, n):
            zi = x[i] - alpha if xi is None else x[i] - alpha - xi[i - 1]
            z.append(zi)
            s.append(zi)
            P = self.bases[i](s)
            c = r[i] * zi
            g.append([c * p for p in P])
            u = -k[i] * zi - sum(map(mul, thetas[i], P))
            u = u - gain[i - 1] * (ybar * zeta1 if i == 1 else z[i - 1]) if p.cross_terms else u   # section 9
            if i < n - 1:
                alpha = u / gain[i]
                alphas.append(alpha)
            else:
                v = u / (p.iota_c * gain[i])
        return LawOutput(v, yr, e1, zeta1, omega, z, alphas, g, ratio)

    def theta_rate(self, thetas: Sequence[Sequence], g: Sequence[Sequence]) -> list[list]:
        """theta_i' = g_i - sigma_i theta_i (eqs. 30, 52, 69)."""
        return [[gj - si * tj for gj, tj in zip(gi, th)] for gi, si, th in zip(g, self.params.sigma, thetas)]

    def step_coefficients(self, h: float) -> tuple[list[float], list[float]]:
        """``(E, F)`` of the exact update over ``h``: E_i = exp(-sigma_i h), F_i = (1 - E_i)/sigma_i."""
        coeffs = self._step_cache.get(h)
        if coeffs is None:
            E = [math.exp(-s * h) for s in self.params.sigma]
            F = [-math.expm1(-s * h) / s for s in self.params.sigma]
            coeffs = self._step_cache[h] = (E, F)
        return coeffs

    def theta_step(self, thetas: Sequence[Sequence], g: Sequence[Sequence], h: float) -> list[list]:
        """Exact update of theta over a step ``h`` with the regressors ``g`` held (docs/equations.md, section 6)."""
        E, F = self.step_coefficients(h)
        return [[e * tj + f * gj for tj, gj in zip(th, gi)] for e, f, th, gi in zip(E, F, thetas, g)]
