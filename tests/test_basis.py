"""MTN basis (eq. 6) and Gaussian RBF basis (docs/equations.md, section 8)."""

import itertools
import math

import numpy as np
import pytest

from pptc.controller import MTNBasis, RBFBasis, mtn_size


def _expected_exponents(d, m):
    """Independent construction: all exponent vectors of degree 1..m, by degree,
    then lexicographically in the variables (s1 before s2 ...)."""
    out = []
    for deg in range(1, m + 1):
        level = [e for e in itertools.product(range(deg + 1), repeat=d) if sum(e) == deg]
        level.sort(reverse=True)  # (2,0) s1^2 before (1,1) s1 s2 before (0,2) s2^2
        out.extend(level)
    return out


@pytest.mark.parametrize("d, m", [(1, 1), (1, 4), (2, 2), (2, 3), (3, 3), (3, 1), (4, 2), (5, 3)])
def test_mtn_count_and_order(d, m):
    b = MTNBasis(d, m)
    assert b.size == math.comb(d + m, m) - 1 == mtn_size(d, m)
    assert b.exponents() == _expected_exponents(d, m)


@pytest.mark.parametrize("d, m", [(2, 3), (3, 3), (4, 2)])
def test_mtn_values_are_the_monomials(d, m):
    rng = np.random.default_rng(d * 10 + m)
    s = rng.normal(size=d)
    b = MTNBasis(d, m)
    expected = [np.prod(s ** np.array(e)) for e in b.exponents()]
    assert b(s) == pytest.approx(expected, rel=1e-14)


def test_mtn_paper_sizes():
    assert [MTNBasis(i, 3).size for i in (1, 2, 3)] == [3, 9, 19]  # 31 weights in Example 1


def test_mtn_spec_order_d3_degree2():
    # (s1, s2, s3, s1^2, s1 s2, s1 s3, s2^2, s2 s3, s3^2, ...)
    assert MTNBasis(3, 2).exponents() == [
        (1, 0, 0), (0, 1, 0), (0, 0, 1), (2, 0, 0), (1, 1, 0), (1, 0, 1), (0, 2, 0), (0, 1, 1), (0, 0, 2)]


def test_mtn_complex_step_derivative():
    b = MTNBasis(2, 3)
    s = np.array([0.3, -0.7])
    d = np.array([1.0, 0.5])
    cs = np.array(b(s + 1e-30j * d)).imag / 1e-30
    fd = (np.array(b(s + 1e-6 * d)) - np.array(b(s - 1e-6 * d))) / 2e-6
    assert cs == pytest.approx(fd, rel=1e-7, abs=1e-9)


@pytest.mark.parametrize("bad", [dict(d=0, m=2), dict(d=2, m=0), dict(d=2, m=1.5)])
def test_mtn_bad(bad):
    with pytest.raises(ValueError, match="d|m"):
        MTNBasis(**bad)


def _centre_grid(b):
    """Every centre, shape (size, dim), in the documented basis order (``itertools.product`` over
    the per-input centres, last input fastest)."""
    return np.array(list(itertools.product(*b.centres)))


def test_rbf_shape_and_grid():
    b = RBFBasis([5, 5, 5], [1.0, 0.2, 1.0])
    assert b.size == 125
    grid = _centre_grid(b)
    assert grid.shape == (125, 3)
    assert grid.min(axis=0) == pytest.approx([-1.0, -0.2, -1.0])
    assert grid.max(axis=0) == pytest.approx([1.0, 0.2, 1.0])
    assert b.widths == pytest.approx([0.5, 0.1, 0.5])
    # at a centre its own basis function is 1; its grid neighbour along input 2 is exp(-1)
    j = 62  # the middle centre (0, 0, 0)
    assert grid[j] == pytest.approx([0.0, 0.0, 0.0])
    S = np.array(b(grid[j]))
    assert S[j] == pytest.approx(1.0)
    assert S[j + 1] == pytest.approx(math.exp(-1.0))
    assert S.argmax() == j


def test_rbf_matches_definition():
    b = RBFBasis([7, 5], [1.0, 0.2])
    s = np.array([0.13, -0.04])
    grid = _centre_grid(b)
    expected = np.exp(-(((s - grid) / np.array(b.widths)) ** 2).sum(axis=1))
    assert b(s) == pytest.approx(expected, rel=1e-13)


def test_rbf_spec_sizes():
    assert [RBFBasis((c,) * i, [1.0, 0.2, 1.0][:i]).size for i, c in ((1, 7), (2, 5), (3, 5))] == [7, 25, 125]


@pytest.mark.parametrize("counts, widths, name", [([1], [1.0], "rbf_centres"), ([3], [0.0], "rbf_half_widths"),
                                                  ([3, 3], [1.0], "same")])
def test_rbf_bad(counts, widths, name):
    with pytest.raises(ValueError, match=name):
        RBFBasis(counts, widths)
