"""The law with the plant's known input gains g_i (docs/equations.md, section 9).

- g_i = 1 (the default) is the paper's law to the bit: x / 1.0 and iota_c * 1.0 are exact;
- the straight-line law (controller FMU, batch kernels) is the generic law to the bit with any gains;
- each virtual control and v are the paper's divided by their gain;
- the controller FMU's g1..gn parameters run through fmpy and the batch engine equals them to the bit on
  a plant whose gains sit inside the chain (plants/motor_link.toml), and that design holds the funnel.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pptc.config.scenario import load_scenario
from pptc.controller import Band, BoundViolation, ControllerParameters, PPTCLaw
from pptc.controller.lawgen import compile_law
from pptc.fmubuild import BUILTIN_NAMES
from pptc.studies.points import PointSpec

from test_batch_engine import _assert_same, _batch, _exact, _fmu
from test_lawgen import _outputs_equal

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _random_design(rng, n: int, m: int, gains) -> ControllerParameters:
    return ControllerParameters(k=tuple(rng.uniform(0.5, 60, n)), r=tuple(rng.uniform(0.01, 3, n)), m=m,
                                w1=rng.uniform(0.1, 1), w2=rng.uniform(0.01, 0.1), w3=rng.uniform(0.01, 1),
                                iota_c=rng.uniform(1, 5), yr_amplitude=rng.uniform(0, 1), g=gains)


def _samples(rng, law, count: int = 200):
    for _ in range(count):
        t = float(rng.uniform(0, 60))
        x = [float(v) for v in rng.normal(scale=0.3, size=law.params.order)]
        if rng.random() < 0.8:          # most samples inside the band (e1 within 0.45 omega), some outside
            x[0] = law.ref(t) + float(rng.uniform(-0.45, 0.45)) * law.perf.omega(t)
        thetas = [[float(v) for v in rng.normal(scale=rng.choice([0.0, 1.0, 10.0]), size=s)] for s in law.sizes]
        yield t, x, thetas


@pytest.mark.parametrize("n, m", [(2, 3), (3, 2), (4, 3), (8, 2)])
def test_the_straight_line_law_with_gains_is_the_generic_law(n, m):
    rng = np.random.default_rng(7 * n + m)
    gains = tuple(float(s * g) for s, g in zip(rng.choice([-1.0, 1.0], n), rng.uniform(0.05, 1000.0, n)))
    law = PPTCLaw(_random_design(rng, n, m, gains), Band.symmetric())
    fast = compile_law(law)
    evaluated = 0
    for t, x, thetas in _samples(rng, law):
        try:
            slow = law.evaluate(t, x, thetas)
        except BoundViolation:
            with pytest.raises(BoundViolation):
                fast(t, x, thetas)
            continue
        _outputs_equal(fast(t, x, thetas), slow)
        evaluated += 1
    assert evaluated > 100


@pytest.mark.parametrize("n", [2, 3, 5])
def test_unit_gains_are_the_papers_law_and_other_gains_divide_each_virtual_control(n):
    rng = np.random.default_rng(n)
    paper = _random_design(rng, n, 3, None)
    gains = tuple(rng.uniform(0.1, 50.0, n))
    unit, scaled = PPTCLaw(paper, Band.symmetric()), PPTCLaw(paper.replace(g=gains), Band.symmetric())
    compared = 0
    for t, x, thetas in _samples(rng, unit):
        try:
            a = unit.evaluate(t, x, thetas)
        except BoundViolation:
            continue
        one = PPTCLaw(paper.replace(g=(1.0,) * n), Band.symmetric()).evaluate(t, x, thetas)
        assert (one.v, one.alpha) == (a.v, a.alpha)       # the default is the paper's law, to the bit
        # with the gains, alpha_1 is the paper's over g_1 (the same z_2 as the network inputs differ after)
        b = scaled.evaluate(t, x, thetas)
        assert b.alpha[0] == pytest.approx(a.alpha[0] / gains[0], rel=1e-12)
        compared += 1
    assert compared > 100
    # the last step: with every z and network output the same, v = u / (iota_c g_n)
    last = paper.replace(g=(1.0,) * (n - 1) + (gains[-1],))
    t, x, thetas = next(iter(_samples(np.random.default_rng(1), unit)))
    x[0] = unit.ref(t)                    # e1 = 0: inside the band
    got = PPTCLaw(last, Band.symmetric()).evaluate(t, x, thetas)
    ref = PPTCLaw(last.replace(g=(1.0,) * n), Band.symmetric()).evaluate(t, x, thetas)
    assert got.z == ref.z and got.v == pytest.approx(ref.v / gains[-1], rel=1e-12)


def test_gains_must_be_finite_and_non_zero():
    for bad, name in (((1.0, 0.0), "g2"), ((math.nan, 1.0), "g1"), ((1.0, math.inf), "g2")):
        with pytest.raises(ValueError, match=name):
            ControllerParameters(k=(1.0, 1.0), r=(1.0, 1.0), g=bad)
    with pytest.raises(ValueError, match="g must have 2 entries"):
        ControllerParameters(k=(1.0, 1.0), r=(1.0, 1.0), g=(1.0,))


def test_the_motor_link_with_its_known_gains_holds_and_the_batch_equals_the_fmus(built_fmus, tmp_path):
    """plants/motor_link.toml (g2 = 5, g3 = 10) with scenarios/motor-link.toml's design over 3 s: through
    fmpy the funnel holds; the batch engine gives the same rows to the bit (compiled path)."""
    path = SCENARIOS / "motor-link.toml"
    scenario = load_scenario(path, BUILTIN_NAMES)
    wound = {"controller.k2": 20.0, "controller.k3": 20.0}      # commands past the 24 V actuator
    sets = [{"plant.iota": 2.5}, {"plant.iota": 3.1635}, wound]
    specs = [PointSpec(f"p{i}", "gains", {}, values, 1e-3, 3.0, "gauss-seidel", 10, False, str(path),
                       str(tmp_path / "points" / f"p{i}")) for i, values in enumerate(sets)]
    batch, fmu = _batch(scenario, specs), _fmu(specs)
    for spec in specs[:2]:
        assert fmu[spec.id]["status"] == "ok", fmu[spec.id]
    assert fmu["p2"]["status"] == "bound_violated" and fmu["p2"]["saturated_fraction"] > 0.01
    assert fmu["p2"]["max_abs_v_applied"] == 24.0
    for spec in specs:
        _assert_same(spec, fmu[spec.id], batch[spec.id], exact=_exact())
        assert batch[spec.id]["saturated_fraction"] == fmu[spec.id]["saturated_fraction"]
