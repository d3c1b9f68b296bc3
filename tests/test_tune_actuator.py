"""A tuning respects the actuator (issue 32, item 4; docs/tuning.md, "Defaults"): the plant's limits are hard
criteria, the default objective weighs chatter, the search starts from the base scenario's values, a value
at a bound is named, and the whole command's time is said beside the search's."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pptc.config.tune import TunedParameter
from pptc.studies.tune_defaults import CHATTER, SATURATION_BOUND, at_bounds

ROOT = Path(__file__).resolve().parent.parent

TUNING = """name = "tune-motor"
scenario = "{scenario}"
seed = 3

[run]
stop = 2.0
decimation = 10

[[tune]]
parameter = "controller.k2"
low = 20.0
high = 200.0
scale = "log"

[robustness]
samples = 3
seed = 1
[[robustness.axis]]
parameter = "plant.iota"
low = 0.7
high = 1.3
relative = true

[budget]
evaluations = 12
population = 5
"""


def test_a_tune_of_a_limited_plant_keeps_the_actuator_and_starts_from_the_scenario(tmp_path):
    tuning = tmp_path / "tune.toml"
    tuning.write_text(TUNING.format(scenario=ROOT / "scenarios" / "motor-link.toml"))
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "pptc.cli", "tune", str(tuning), "--out", str(out), "--workers", "1",
                           "--no-figures", "--no-report"], capture_output=True, text=True, timeout=900)
    assert done.returncode in (0, 3), done.stderr
    summary = json.loads((out / "tune.json").read_text())
    assert summary["criteria"] == {"max_abs_v": 24.0, "saturated_fraction": SATURATION_BOUND,
                                   "v_total_variation_per_s": CHATTER * 48.0}
    assert summary["start"]["controller.k2"] == pytest.approx(80.0, rel=1e-12)                # motor-link.toml's k2, not the FMU's 2
    assert "the whole command:" in done.stdout
    if summary["best"]["holds"]:                     # the checks ran: fresh draws through the FMUs too
        assert summary["fresh_fmu"]["engine"] == "fmu" and summary["fresh_fmu"]["draws"] == 3
        assert "through the FMUs on fresh draws" in done.stdout
    tuned = (out / "tuned.toml").read_text()
    assert "saturated_fraction" in (out / "check.toml").read_text() and "controller" in tuned


def test_the_default_objective_weighs_chatter(tmp_path):
    from pptc.config.tune import load_tune

    tuning = tmp_path / "tune.toml"
    tuning.write_text(TUNING.format(scenario=ROOT / "scenarios" / "motor-link.toml"))
    tune = load_tune(tuning)
    assert tune.objective["v_total_variation_per_s"] > 0 and tune.objective["rms_e1_last_10s"] > 0


@pytest.mark.parametrize("value, log, expected", [(199.0, True, ["high"]), (20.1, False, ["low"]), (60.0, True, [])])
def test_a_value_at_a_bound_is_named_with_the_advice(value, log, expected):
    entry = TunedParameter(("controller.k2",), 20.0, 200.0, log, None, "tune[0]")
    found = at_bounds([entry], {"controller.k2": value})
    assert [f["bound"] for f in found] == expected
    assert all("widen it" in f["advice"] and "tune[0]" in f["advice"] for f in found)


def test_the_tunings_own_criteria_win_over_the_actuators_defaults():
    """A bound the tuning gives itself stays; the actuator adds only the ones it does not give."""
    from types import SimpleNamespace

    from pptc.studies.tune_defaults import actuator_criteria

    setup = SimpleNamespace(description=SimpleNamespace(limits={"v_min": -24.0, "v_max": 24.0, "v_rate_max": 2000.0}),
                            plant_defaults={}, plant=SimpleNamespace(parameters={"v_max": 12.0}))
    assert actuator_criteria(setup, {}) == {"max_abs_v": 24.0, "saturated_fraction": SATURATION_BOUND,
                                            "v_total_variation_per_s": CHATTER * 36.0}
    given = {"max_abs_v": 5.0, "saturated_fraction": 0.5, "v_total_variation_per_s": 1.0}
    assert actuator_criteria(setup, given) == {}


def test_the_fresh_draws_through_the_fmus_are_the_tunings_to_choose(tmp_path):
    """``[check] fmu_draws``: how many fresh draws also run through the FMUs (default 8; 0 for none); a bad
    value or key is one line naming it."""
    from pptc.config.tune import DEFAULT_FMU_DRAWS, load_tune
    from pptc.errors import ScenarioError

    tuning = tmp_path / "tune.toml"
    base = TUNING.format(scenario=ROOT / "scenarios" / "motor-link.toml")
    tuning.write_text(base)
    assert load_tune(tuning).fmu_draws == DEFAULT_FMU_DRAWS == 8
    tuning.write_text(base + "\n[check]\nfmu_draws = 0\n")
    assert load_tune(tuning).fmu_draws == 0
    for bad, key in (("fmu_draws = -1", "check.fmu_draws"), ("fmu_draws = 2.5", "check.fmu_draws"),
                     ("fmu_draws = true", "check.fmu_draws"), ("fmu_draw = 3", "fmu_draw")):
        tuning.write_text(base + f"\n[check]\n{bad}\n")
        with pytest.raises(ScenarioError, match=key):
            load_tune(tuning)


@pytest.mark.parametrize("path", sorted((ROOT / "scenarios").glob("tune-*.toml")), ids=lambda p: p.name)
def test_every_shipped_tuning_reads(path):
    """The shipped tunings read as tunings; those of the design issue's plants check 32 fresh draws through
    the FMUs and start from a `pptc design` scenario that knows the actuator."""
    from pptc.config.tune import load_tune
    from pptc.fmubuild import BUILTIN_NAMES

    tune = load_tune(path, BUILTIN_NAMES)
    assert tune.parameters and tune.study.blocks[0].samples >= 8
    if path.stem in ("tune-motor-link", "tune-flexible-joint"):
        assert tune.fmu_draws == 32 == tune.study.blocks[0].samples
        assert "limits_known = true" in tune.study.scenario_path.read_text()


def _tuned(tmp_path, name: str, *extra) -> tuple[dict, list]:
    import csv

    out = tmp_path / name
    done = subprocess.run([sys.executable, "-m", "pptc.cli", "tune", str(ROOT / "scenarios" / f"{name}.toml"),
                           "--out", str(out), "--workers", "2", "--no-figures", "--no-report", *extra],
                          capture_output=True, text=True, timeout=1400)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    with open(out / "fresh-fmu" / "points.csv", newline="") as f:
        return json.loads((out / "tune.json").read_text()), list(csv.DictReader(f))


@pytest.mark.slow
@pytest.mark.timeout(1500)
@pytest.mark.parametrize("name, edge, extra", [
    ("tune-motor-link", 24.0, ()),                       # as shipped
    ("tune-flexible-joint", 5.0, ("--seconds", "40")),   # its search cut from 200 s to keep the suite short
], ids=["E", "F"])
def test_the_tuned_design_of_the_issue_plants_holds_on_32_fresh_draws_through_the_fmus(tmp_path, name, edge, extra):
    """Issue 32's plants E and F, tuned from their `pptc design` scenario: the tuned design holds the funnel on
    32 fresh draws through the FMU co-simulation, within the actuator's range and without chatter (at most
    CHATTER actuator ranges per second)."""
    summary, rows = _tuned(tmp_path, name, *extra)
    assert summary["best"]["holds"] and summary["fresh_fmu"]["engine"] == "fmu"
    assert len(rows) == 32 and all(r["status"] == "ok" for r in rows)
    assert max(float(r["max_abs_v"]) for r in rows) <= edge
    assert max(float(r["v_total_variation_per_s"]) for r in rows) <= CHATTER * 2 * edge
    assert summary["check"]["held"] == summary["check"]["draws"] == 32
