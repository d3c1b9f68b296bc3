"""The paper's designs live in the example scenarios; the in-process presets (for the oracles) must agree."""

import tomllib
from pathlib import Path

import pytest

from pptc.controller import generic_parameters, preset

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _design(case, approximator="mtn"):
    p = preset(case, approximator=approximator)
    values = {"iota_c": p.iota_c, "yr_amplitude": p.yr_amplitude, "m": p.m}
    for name in ("k", "r"):
        values.update({f"{name}{i}": v for i, v in enumerate(getattr(p, name), start=1)})
    if approximator == "rbf":
        values.update({f"rbf_centres{i}": c for i, c in enumerate(p.rbf_centres, start=1)})
        values.update({f"rbf_half_width{i}": w for i, w in enumerate(p.rbf_half_widths, start=1)})
    return values


@pytest.mark.parametrize("scenario, instance, case, approximator", [
    ("example1.toml", "controller", "example1", "mtn"),
    ("example2.toml", "controller", "example2", "mtn"),
    ("example3.toml", "controller_mtn", "example1", "mtn"),
    ("example3.toml", "controller_rbf", "example1", "rbf"),
])
def test_example_scenarios_set_the_papers_design(scenario, instance, case, approximator):
    params = tomllib.loads((SCENARIOS / scenario).read_text())["instances"][instance]["parameters"]
    for name, value in _design(case, approximator).items():
        assert name in params, f"{scenario}: {instance}.{name} is not set"
        assert params[name] == pytest.approx(value, rel=0, abs=0), (scenario, name)


def test_generic_defaults_are_not_a_paper_design():
    """The FMUs' defaults are the same for every order, so each example must set its own design."""
    for n in range(2, 9):
        g = generic_parameters(n)
        assert g.k == (2.0,) * n and g.r == (1.0,) * n
    assert preset("example1").k != generic_parameters(3).k
    assert preset("example2").r != generic_parameters(2).r
