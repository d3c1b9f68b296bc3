"""Approximator bases behind one interface: MTN polynomials and Gaussian RBFs.

An approximator network outputs ``theta^T S(s)``; the controller only needs a
basis object with ``size``, ``dim`` and ``__call__(s) -> list``, so the
choice of approximator is a parameter, not a fork of the code. Bases return
plain Python lists: for the sizes here (3 to 125 terms) list arithmetic beats
numpy's per-call cost, and lists carry complex numbers for the complex step.

- :class:`MTNBasis` - multi-dimensional Taylor network P_m(s) (paper eq. 6):
  all monomials of total degree 1..m, ordered by degree, then
  lexicographically (docs/equations.md, section 4); length C(d + m, m) - 1.
- :class:`RBFBasis` - Gaussian radial basis on a tensor grid (docs/equations.md, section 8).

Both evaluate real and complex inputs (the complex step of the oracle).
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Sequence

import numpy as np

from .checks import integer_at_least

__all__ = ["MTNBasis", "RBFBasis", "mtn_size"]


def mtn_size(d: int, m: int) -> int:
    """Number of MTN terms: C(d + m, m) - 1.

    >>> mtn_size(3, 3)
    19
    """
    return math.comb(d + m, m) - 1


class MTNBasis:
    """P_m(s) of eq. (6): monomials of degree 1..m in d variables.

    Parameters
    ----------
    d : int
        Input dimension (>= 1).
    m : int
        Order (>= 1).

    Examples
    --------
    >>> b = MTNBasis(2, 2)
    >>> b.exponents()
    [(1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
    >>> b([2.0, 3.0])
    [2.0, 3.0, 4.0, 6.0, 9.0]
    """

    def __init__(self, d: int, m: int) -> None:
        integer_at_least("d (MTN input dimension)", d, 1, "MTN basis")
        integer_at_least("m (MTN order)", m, 1)
        self.dim, self.order = d, m
        # Terms of degree k are combinations with replacement of the d indices,
        # in lexicographic order; each is its degree k-1 parent times one s_j.
        self._combos: list[tuple[int, ...]] = [(j,) for j in range(d)]
        self._products: list[tuple[int, int]] = []   # (parent term, variable) per term of degree >= 2
        prev = {c: i for i, c in enumerate(self._combos)}
        for k in range(2, m + 1):
            start = len(self._combos)
            level = list(itertools.combinations_with_replacement(range(d), k))
            self._products.extend((prev[c[:-1]], c[-1]) for c in level)
            self._combos.extend(level)
            prev = {c: start + i for i, c in enumerate(level)}
        self.size = len(self._combos)

    def exponents(self) -> list[tuple[int, ...]]:
        """Exponent vector of each term, in basis order."""
        out = []
        for c in self._combos:
            e = [0] * self.dim
            for j in c:
                e[j] += 1
            out.append(tuple(e))
        return out

    def __call__(self, s: Sequence) -> list:
        out = list(s[: self.dim])
        append = out.append
        for parent, var in self._products:
            append(out[parent] * s[var])
        return out

    def __repr__(self) -> str:
        return f"MTNBasis(d={self.dim}, m={self.order})"


class RBFBasis:
    """Gaussian RBFs S_j(s) = exp(-sum_d ((s_d - c_jd) / b_d)^2) on a tensor grid.

    Centres along input d are ``counts[d]`` equally spaced points in
    ``[-half_widths[d], half_widths[d]]``; the width b_d is the grid spacing.
    The basis order is that of ``itertools.product`` over the per-input
    centres (last input fastest).

    Parameters
    ----------
    counts : sequence of int
        Centres per input (each >= 2).
    half_widths : sequence of float
        Half-width of the grid per input (each > 0).

    Examples
    --------
    >>> b = RBFBasis([3], [1.0])
    >>> [round(value, 4) for value in b([0.0])]
    [0.3679, 1.0, 0.3679]
    """

    def __init__(self, counts: Sequence[int], half_widths: Sequence[float]) -> None:
        if len(counts) != len(half_widths) or len(counts) < 1:
            raise ValueError("RBF grid: counts and half_widths must have the same, non-zero length")
        for c in counts:
            if not isinstance(c, (int, np.integer)) or c < 2:
                raise ValueError(f"controller parameter rbf_centres must be integers >= 2, got {c!r}")
        for w in half_widths:
            if not isinstance(w, (int, float)) or not math.isfinite(w) or not w > 0:
                raise ValueError(f"controller parameter rbf_half_widths must be numbers > 0, got {w!r}")
        self.dim = len(counts)
        self.counts = tuple(int(c) for c in counts)
        self.half_widths = tuple(float(w) for w in half_widths)
        self.centres = [np.linspace(-w, w, c) for c, w in zip(self.counts, self.half_widths)]
        self.widths = [2.0 * w / (c - 1) for c, w in zip(self.counts, self.half_widths)]
        self.size = math.prod(self.counts)

    def __call__(self, s: Sequence) -> list:
        out: Any = None
        for d in range(self.dim):
            u = (s[d] - self.centres[d]) / self.widths[d]
            v = -(u * u)          # libm's exp, as the batch kernels (numpy's differs in the last bit)
            g = np.exp(v) if np.iscomplexobj(v) else np.array([math.exp(x) for x in v.tolist()])
            out = g if out is None else np.multiply.outer(out, g).ravel()
        return out.tolist()

    def __repr__(self) -> str:
        return f"RBFBasis(counts={self.counts}, half_widths={self.half_widths})"
