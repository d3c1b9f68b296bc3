"""The controller that knows its actuator (docs/equations.md, section 10): the command it sends stays
within the range and the rate, the auxiliary states xi move exactly as written, the estimates do not wind
up while v sits at a limit, the straight-line law is the generic one with xi, and the FMU state carries it all."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pptc.controller import Band, BoundViolation, ControllerParameters, PPTCLaw, SampledController
from pptc.controller.actuator import ActuatorCompensation
from pptc.controller.lawgen import compile_law

from pptc.config.scenario import load_scenario
from pptc.fmubuild import BUILTIN_NAMES
from pptc.studies.points import PointSpec

from fmu_harness import Instance
from test_batch_engine import _assert_same, _batch, _exact, _fmu
from test_fmu_state_restore import _drive
from test_lawgen import _outputs_equal

ROOT = Path(__file__).resolve().parent.parent
LIMITED = dict(limits_known=True, v_min=-2.0, v_max=3.0, v_rate_max=100.0)


def _params(n=3, **changes):
    return ControllerParameters(k=(2.0, 5.0, 7.0)[:n], r=(1.0,) * n, **{**LIMITED, **changes})


def test_the_command_sent_stays_within_the_range_and_the_rate():
    comp = ActuatorCompensation(_params())
    assert comp.limit(10.0, 0.0) == 3.0 and comp.limit(-10.0, 0.0) == -2.0    # the first point: the range only
    comp.advance(1e-3)                                                          # -2.0 sent at t = 0
    assert comp.limit(10.0, 1e-3) == pytest.approx(-2.0 + 100.0 * 1e-3, abs=1e-15)    # then the rate too
    assert comp.limit(-1.95, 1e-3) == -1.95                                     # within both: unchanged


def test_the_auxiliary_states_move_exactly_with_their_inputs_held():
    p = _params(g=(1.0, 5.0, 10.0), iota_c=2.0)
    comp = ActuatorCompensation(p)
    comp.xi = [0.3, -0.2]
    comp.limit(10.0, 0.0)                   # sends 3.0: deficit -7
    h = 2e-3
    comp.advance(h)
    k2, k3 = p.k[1], p.k[2]
    want2 = math.exp(-k2 * h) * 0.3 + (1 - math.exp(-k2 * h)) / k2 * (5.0 * -0.2)
    want3 = math.exp(-k3 * h) * -0.2 + (1 - math.exp(-k3 * h)) / k3 * (10.0 * 2.0 * -7.0)
    assert comp.xi == pytest.approx([want2, want3], rel=1e-13)
    state = comp.get_state()
    other = ActuatorCompensation(p)
    other.set_state(state)
    assert other.get_state() == state


@pytest.mark.parametrize("n, m", [(2, 3), (3, 2), (5, 2)])
def test_the_straight_line_law_with_xi_is_the_generic_law(n, m):
    rng = np.random.default_rng(n * 11 + m)
    p = ControllerParameters(k=tuple(rng.uniform(0.5, 60, n)), r=tuple(rng.uniform(0.1, 3, n)), m=m,
                             g=tuple(rng.uniform(0.2, 20, n)), limits_known=True, v_min=-5.0, v_max=5.0)
    law = PPTCLaw(p, Band.symmetric())
    fast = compile_law(law)
    compared = 0
    for _ in range(200):
        t = float(rng.uniform(0, 30))
        x = [float(v) for v in rng.normal(scale=0.3, size=n)]
        x[0] = law.ref(t) + float(rng.uniform(-0.45, 0.45)) * law.perf.omega(t)
        xi = [float(v) for v in rng.normal(scale=0.5, size=n - 1)]
        thetas = [[float(v) for v in rng.normal(size=s)] for s in law.sizes]
        try:
            slow = law.evaluate(t, x, thetas, xi=xi)
        except BoundViolation:
            continue
        _outputs_equal(fast(t, x, thetas, xi), slow)
        compared += 1
    assert compared > 100


def test_without_limits_known_the_controller_is_the_papers():
    p = ControllerParameters(k=(2.0, 2.0), r=(1.0, 1.2))
    assert SampledController(p).actuator is None and not p.limits_known


def test_bad_limits_name_the_parameter():
    for changes, name in (({"v_min": 3.0}, "v_max"), ({"v_rate_max": -1.0}, "v_rate_max"),
                          ({"v_max": math.inf}, "v_max")):
        with pytest.raises(ValueError, match=name):
            _params(**changes)


def _max_abs(path: Path, column: str) -> float:
    with open(path, newline="") as f:
        return max(abs(float(row[column])) for row in csv.DictReader(f))


def test_the_estimates_and_the_command_do_not_wind_up_at_the_limits(tmp_path):
    """motor-link with k2 = k3 = 20 sits at its 24 V limit: the paper's law winds its command up to 1e4 and
    more and theta3 to about 1000 by 2.8 s; knowing the limits, the command stays within 24 V and theta3
    an order of magnitude lower (measured 18 against 1011)."""
    peaks = {}
    for known in ("false", "true"):
        out = tmp_path / known
        args = [sys.executable, "-m", "pptc.cli", "run", str(ROOT / "scenarios" / "motor-link.toml"), "--out",
                str(out), "--stop", "2.8", "--no-figures", "--quiet"]
        for s in (f"controller.limits_known={known}", "controller.v_min=-24", "controller.v_max=24",
                  "controller.v_rate_max=2000", "controller.k2=20", "controller.k3=20"):
            args += ["--set", s]
        done = subprocess.run(args, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        peaks[known] = {c: _max_abs(out / "results.csv", f"controller.{c}") for c in ("v", "theta3_norm")}
    assert peaks["false"]["v"] > 1e3 and peaks["true"]["v"] <= 24.0
    assert peaks["true"]["theta3_norm"] < 0.1 * peaks["false"]["theta3_norm"]


def test_the_fmu_state_carries_the_compensation(built_fmus):
    """Saved mid-run with the limits biting and restored into a fresh instance: the same outputs after."""
    start = {"k1": 40.0, "k2": 10.0, "k3": 25.0, "limits_known": True, "v_min": -0.05, "v_max": 0.05,
             "v_rate_max": 5.0}
    with Instance(built_fmus["PptcControllerN3"], "a", start) as a:
        before = _drive(a, 0, 800, False)
        blob = a.fmu.serializeFMUstate(a.fmu.getFMUstate())
        want = _drive(a, 800, 300, False)
    assert max(abs(row[0]) for row in before) == 0.05          # v (the first output) sat at the range
    with Instance(built_fmus["PptcControllerN3"], "b") as b:
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
        got = _drive(b, 800, 300, False)
    assert got == want


@pytest.mark.skipif(not __import__("pptc.batch.kernel", fromlist=["available"]).available(),
                    reason="the batch engine runs this law on its compiled kernels only (numba)")
def test_the_batch_engine_runs_it_to_the_fmus_bits(built_fmus, tmp_path):
    """A +-30 % hysteresis Monte Carlo of motor-link with the compensation on, in one batch with a point whose
    command sits at the limits until the funnel breaks and points with other controller limits than the
    plant's: every metric, status and end time equal to the FMU engine's."""
    path = ROOT / "scenarios" / "motor-link.toml"
    scenario = load_scenario(path, BUILTIN_NAMES)
    known = {"controller.limits_known": True, "controller.v_min": -24.0, "controller.v_max": 24.0,
             "controller.v_rate_max": 2000.0}
    rng = np.random.default_rng(32)
    sets = [{**known, "controller.k2": 20.0, "controller.k3": 20.0}, {**known, "controller.v_max": 20.0},
            {**known, "controller.v_rate_max": 0.0}]
    sets += [{**known, **{f"plant.{name}": float(value * rng.uniform(0.7, 1.3))
                          for name, value in (("hbar", 1.0), ("iota", 3.1635), ("Lambda", 0.345))}} for _ in range(5)]
    specs = [PointSpec(f"p{i}", "mc", {}, values, 1e-3, 3.0, "gauss-seidel", 10, False, str(path),
                       str(tmp_path / "points" / f"p{i}")) for i, values in enumerate(sets)]
    batch, fmu = _batch(scenario, specs), _fmu(specs)
    assert fmu["p0"]["status"] == "bound_violated" and fmu["p0"]["max_abs_v"] == 24.0
    assert sum(fmu[s.id]["status"] == "ok" for s in specs) >= 6
    for spec in specs:
        _assert_same(spec, fmu[spec.id], batch[spec.id], exact=_exact())
        assert batch[spec.id]["saturated_fraction"] == fmu[spec.id]["saturated_fraction"]
