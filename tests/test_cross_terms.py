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


def test_the_controller_fmu_takes_cross_terms(tmp_path):
    run = lambda out, *sets: subprocess.run(                                              # noqa: E731
        [sys.executable, "-m", "pptc.cli", "run", str(ROOT / "scenarios" / "example1.toml"), "--stop", "2",
         "--out", str(tmp_path / out), "--no-figures", "--no-report", "--quiet", *sets], capture_output=True, text=True)
    assert run("plain").returncode == 0
    done = run("cross", "--set", "controller.cross_terms=true")
    assert done.returncode in (0, 3), done.stderr
    plain, cross = (json.loads((tmp_path / f / "summary.json").read_text()) for f in ("plain", "cross"))
    assert plain["max_abs_v"] != cross["max_abs_v"]


def test_the_batch_engine_runs_the_cross_terms_to_the_fmus_bits(built_fmus, tmp_path, monkeypatch):
    """The motor-driven link's design with the cross terms, with and without the actuator's compensation,
    under draws of its hysteresis, in one study beside points without them: every metric, status and end
    time the FMU engine's; the numpy path refuses the law rather than run another in its place."""
    from pptc.config.scenario import load_scenario
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.studies.points import PointSpec

    from test_batch_engine import _assert_same, _batch, _exact, _fmu

    path = ROOT / "scenarios" / "motor-link-design.toml"
    scenario = load_scenario(path, BUILTIN_NAMES)
    rng = np.random.default_rng(5)
    sets = [{"controller.cross_terms": True}, {"controller.cross_terms": True, "controller.limits_known": False},
            {"controller.cross_terms": False}]
    sets += [{"controller.cross_terms": True, **{f"plant.{name}": float(value * rng.uniform(0.7, 1.3))
                                                 for name, value in (("hbar", 1.0), ("iota", 3.1635), ("Lambda", 0.345))}}
             for _ in range(4)]
    specs = [PointSpec(f"p{i}", "mc", {}, values, 1e-3, 2.0, "gauss-seidel", 10, False, str(path),
                       str(tmp_path / "points" / f"p{i}")) for i, values in enumerate(sets)]
    batch, fmu = _batch(scenario, specs), _fmu(specs)
    assert fmu["p0"]["max_abs_v"] != fmu["p2"]["max_abs_v"]              # the terms change the run
    for spec in specs:
        _assert_same(spec, fmu[spec.id], batch[spec.id], exact=_exact())

    from pptc.batch.loop import run_problem
    from pptc.studies.batch_points import batch_setup, group_points

    problems, _ = group_points(batch_setup(scenario), scenario, specs[1:2])        # cross terms, no compensation
    assert problems[0].cross and not problems[0].compensated
    monkeypatch.setenv("PPTC_BATCH_KERNELS", "0")
    with pytest.raises(ValueError, match="cross_terms"):
        run_problem(problems[0])
