"""The cross terms of backstepping, an option beyond the paper (``cross_terms``, docs/equations.md, section 9).

- off (the default) the law is the paper's: the printed law is the golden one (tests/test_printed_code.py);
- on, the straight-line law (the controller FMU's) is the generic law to the bit, with and without the
  actuator's compensation, and each virtual control after the first and v carry exactly the step before's
  term: g_1 Ybar zeta1, then g_{i-1} z_{i-1};
- the controller FMU takes ``cross_terms`` through fmpy; the batch engine says it does not run it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pptc.controller import Band, BoundViolation, ControllerParameters, PPTCLaw
from pptc.controller.lawgen import compile_law

from test_known_gains import _random_design, _samples
from test_lawgen import _outputs_equal

ROOT = Path(__file__).resolve().parent.parent


def _with(p: ControllerParameters, **changes) -> ControllerParameters:
    import dataclasses

    return dataclasses.replace(p, **changes)


@pytest.mark.parametrize("n, m, compensated", [(2, 3, False), (3, 2, True), (4, 3, False), (4, 3, True), (6, 2, True)])
def test_the_straight_line_law_with_cross_terms_is_the_generic_law(n, m, compensated):
    rng = np.random.default_rng(11 * n + m)
    gains = tuple(float(g) for g in rng.uniform(0.1, 300.0, n))
    params = _with(_random_design(rng, n, m, gains), cross_terms=True, limits_known=compensated, v_min=-5.0, v_max=5.0)
    law = PPTCLaw(params, Band.symmetric())
    fast = compile_law(law)
    evaluated = 0
    for t, x, thetas in _samples(rng, law):
        xi = [float(v) for v in rng.normal(scale=0.1, size=n - 1)]
        args = (t, x, thetas, xi) if compensated else (t, x, thetas)
        try:
            slow = law.evaluate(t, x, thetas, xi=xi if compensated else None)
        except BoundViolation:
            with pytest.raises(BoundViolation):
                fast(*args)
            continue
        _outputs_equal(fast(*args), slow)
        evaluated += 1
    assert evaluated > 100


@pytest.mark.parametrize("n", [2, 3, 4])
def test_each_control_carries_the_step_befores_term(n):
    rng = np.random.default_rng(n)
    gains = tuple(float(g) for g in rng.uniform(0.5, 20.0, n))
    plain = PPTCLaw(_random_design(rng, n, 3, gains), Band.symmetric())
    cross = PPTCLaw(_with(plain.params, cross_terms=True), Band.symmetric())
    t, x = 0.7, [plain.ref(0.7) + 0.1 * plain.perf.omega(0.7)] + [float(v) for v in rng.normal(size=n - 1)]
    thetas = [[0.0] * s for s in plain.sizes]
    a, b = plain.evaluate(t, x, thetas), cross.evaluate(t, x, thetas)
    assert a.alpha[0] == b.alpha[0] and a.z[1] == b.z[1]                 # alpha1 has no step before
    p = plain.params
    ybar = plain.band.transform(a.e1, a.omega, __import__("math"))[1]
    expected_first = -gains[0] * ybar * a.zeta1                            # in g_2 alpha_2 (or g_n iota_c v)
    if n == 2:
        assert b.v * p.iota_c * gains[1] == pytest.approx(a.v * p.iota_c * gains[1] + expected_first, rel=1e-12)
    else:
        assert b.alpha[1] * gains[1] == pytest.approx(a.alpha[1] * gains[1] + expected_first, rel=1e-12)
    assert b.v != a.v


def test_the_controller_fmu_takes_cross_terms_and_the_batch_engine_says_it_does_not(tmp_path):
    run = lambda out, *sets: subprocess.run(                                              # noqa: E731
        [sys.executable, "-m", "pptc.cli", "run", str(ROOT / "scenarios" / "example1.toml"), "--stop", "2",
         "--out", str(tmp_path / out), "--no-figures", "--no-report", "--quiet", *sets], capture_output=True, text=True)
    assert run("plain").returncode == 0
    done = run("cross", "--set", "controller.cross_terms=true")
    assert done.returncode in (0, 3), done.stderr
    plain, cross = (json.loads((tmp_path / f / "summary.json").read_text()) for f in ("plain", "cross"))
    assert plain["max_abs_v"] != cross["max_abs_v"]
    assert json.loads((tmp_path / "cross" / "provenance.json").read_text())  # a run through fmpy, recorded

    from pptc.config.scenario import load_scenario
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.studies.batch_points import batch_reason

    text = (ROOT / "scenarios" / "example1.toml").read_text()
    marker = "[instances.controller.parameters]"
    assert marker in text
    scenario_path = tmp_path / "cross.toml"
    scenario_path.write_text(text.replace(marker, marker + "\ncross_terms = true", 1))
    reason = batch_reason(load_scenario(scenario_path, BUILTIN_NAMES))
    assert isinstance(reason, str) and "cross_terms" in reason
