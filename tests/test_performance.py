"""Performance function, band and error transformation (eqs. 10-22, docs/equations.md, section 3)."""

import cmath
import math

import pytest

from pptc.controller import Band, InitialErrorOutsideBand, PerformanceFunction, SampledController, preset, resolve_band


def test_omega():
    p = PerformanceFunction(0.3, 0.05, 0.1)
    assert p.omega(0.0) == pytest.approx(0.35)
    assert p.omega(1e9) == pytest.approx(0.05)
    assert p.omega_dot(2.0) == pytest.approx(-0.03 * math.exp(-0.2))


@pytest.mark.parametrize("name", ["w1", "w2", "w3"])
def test_omega_parameters_positive(name):
    with pytest.raises(ValueError, match=name):
        PerformanceFunction(**{name: 0.0})


def test_symmetric_transform_is_tan_pi_e_over_omega():
    b = Band.symmetric()
    for e1 in (-0.1, 0.0, 0.05, 0.17):
        zeta, ybar = b.transform(e1, 0.35)
        assert zeta == pytest.approx(math.tan(math.pi * e1 / 0.35), rel=1e-12, abs=1e-15)
        assert ybar == pytest.approx(math.pi / (0.35 * math.cos(math.pi * e1 / 0.35) ** 2), rel=1e-12)


@pytest.mark.parametrize("band", [Band.symmetric(), Band.asymmetric(0.5, 0.1), Band.asymmetric(0.3, -0.1)])
def test_ybar_is_dzeta_de1(band):
    for frac in (-0.8, -0.3, 0.0, 0.4, 0.9):
        omega = 0.2
        e1 = frac * (band.hi if frac > 0 else -band.lo) * omega
        zeta_c, ybar = band.transform(e1 + 1e-30j, omega, cmath)
        assert zeta_c.imag / 1e-30 == pytest.approx(ybar, rel=1e-12)


def test_band_edges_ratio_and_asymmetric_choice():
    assert Band.asymmetric(0.5, 0.2) == Band(-0.5, 1.0)
    assert Band.asymmetric(0.5, 0.0) == Band(-0.5, 1.0)
    assert Band.asymmetric(0.5, -0.2) == Band(-1.0, 0.5)
    b = Band(-0.5, 1.0)
    assert b.edges(0.2) == (-0.1, 0.2)
    assert b.ratio(0.2, 0.2) == pytest.approx(1.0)
    assert b.ratio(-0.1, 0.2) == pytest.approx(1.0)
    assert b.ratio(-0.05, 0.2) == pytest.approx(0.5)
    # tan argument reaches +-pi/2 exactly at the edges
    a, c = b.a, b.b
    assert (1.0 - c) / a == pytest.approx(math.pi / 2)
    assert (-0.5 - c) / a == pytest.approx(-math.pi / 2)


def test_initial_error_outside_band_is_refused():
    p = preset("example1")  # y_r(0) = 0, omega(0) = 0.35: band edge 0.175
    with pytest.raises(InitialErrorOutsideBand, match=r"e1\(0\) = 0.2 .*outside"):
        SampledController(p, 0.0, x1_0=0.2)
    with pytest.raises(InitialErrorOutsideBand):
        resolve_band(p, 0.0, -0.175)
    # the asymmetric band (-delta, 1) omega admits it
    band = resolve_band(p.replace(band="asymmetric"), 0.0, 0.2)
    assert band == Band(-0.5, 1.0)


def test_delta_validated():
    with pytest.raises(ValueError, match="delta"):
        preset("example1", band="asymmetric", delta=0.0)
