"""pptc sweep --find-max-step: the scan (grid, refinement) reports a safe step, on oracles and on Example 1."""

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pptc.fmubuild import VARIANTS
from pptc.cli import main
from pptc.config.study import load_study
from pptc.studies.max_step import find_max_step, max_step_grid, refinement_steps, scan_max_step

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BUILTIN = [v.name for v in VARIANTS]


class Oracle:
    """An evaluator whose outcome is a chosen function of the step; counts the steps it is asked for."""

    def __init__(self, holds):
        self.holds = holds
        self.asked = []

    def __call__(self, steps):
        self.asked += list(steps)
        return [{"step": h, "status": "ok" if self.holds(h) else "bound_violated", "funnel_held": self.holds(h)}
                for h in steps]


def check_safe(result, holds):
    """The properties every result has, whatever the oracle."""
    tried = [e["step"] for e in result["evaluations"]]
    assert tried == sorted(set(tried)) and result["runs"] == len(tried)
    safe, failing = result["safe_step"], result["smallest_failing_step"]
    assert all(e["funnel_held"] == holds(e["step"]) for e in result["evaluations"])
    if safe is not None:
        assert holds(safe) and safe in tried
        assert all(holds(h) for h in tried if h <= safe)
    if failing is not None:
        assert not holds(failing) and failing == min(h for h in tried if not holds(h))
        assert safe is None or safe < failing
        assert result["chaotic_band"] == [h for h in tried if h > failing and holds(h)]
    else:
        assert result["chaotic_band"] == [] and all(holds(h) for h in tried)


def example2_like(h):
    """Example 2's pattern: holds up to 0.0071 but not on a thin island at 0.00700-0.00704, fails above
    0.0071 except on 0.0075-0.0077 (chaotic), and holds again on a band far above the boundary."""
    if 0.00700 <= h <= 0.00704:
        return False
    return h < 0.0071 or 0.0075 <= h <= 0.0077 or 0.02 <= h <= 0.025


def test_non_monotone_boundary_gives_a_safe_step_and_the_chaotic_band():
    oracle = Oracle(example2_like)
    result = scan_max_step(oracle, 1e-4, 5e-2, ratio=1.25, resolution=0.01)
    check_safe(result, example2_like)
    assert result["safe_step"] < 0.0070                     # the island below the boundary lowers it
    assert 0.00700 <= result["smallest_failing_step"] <= 0.00704
    band = result["chaotic_band"]
    assert any(0.0071 <= h <= 0.0077 for h in band) and any(0.02 <= h <= 0.025 for h in band)
    assert result["gap"] <= 0.01
    assert len(oracle.asked) == len(set(oracle.asked)) == result["runs"]     # no step run twice
    assert {e["phase"] for e in result["evaluations"]} == {"grid", "refine"}


def test_a_refined_point_that_fails_lowers_the_safe_step():
    # the grid's last safe step is 0.006939 and its first failure 0.008674 (>= 0.0085); the thin
    # failing island at 0.00778-0.00782 is seen only by the refinement (at 0.007793)
    def holds(h):
        return not (0.00778 <= h <= 0.00782) and h < 0.0085

    result = scan_max_step(Oracle(holds), 1e-4, 5e-2)
    check_safe(result, holds)
    assert 0.00778 <= result["smallest_failing_step"] <= 0.00782 and result["safe_step"] < 0.00778
    assert result["chaotic_band"] and all(0.00782 < h < 0.0085 for h in result["chaotic_band"])


@pytest.mark.parametrize("resolution", [0.002, 0.01, 0.05])
@pytest.mark.parametrize("boundary", [1.234e-4, 3.3e-3, 0.0118, 0.0333, 0.0499])
def test_monotone_boundary_is_found_to_the_resolution(boundary, resolution):
    def holds(h):
        return h < boundary

    result = scan_max_step(Oracle(holds), 1e-4, 5e-2, ratio=1.25, resolution=resolution)
    check_safe(result, holds)
    safe, failing = result["safe_step"], result["smallest_failing_step"]
    assert safe < boundary <= failing
    assert failing / safe - 1 <= resolution and result["gap"] == pytest.approx(failing / safe - 1)
    assert result["chaotic_band"] == [] and result["note"] == ""


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(1e-4, 5e-2), st.floats(1.0, 1.3)), max_size=6),
       st.floats(1.01, 2.0), st.floats(0.002, 0.2))
def test_never_reports_a_failing_step(islands, ratio, resolution):
    """Random failing islands [a, a*w]: the result never calls a failing step safe, and is within
    the resolution whenever a step fails."""
    def holds(h):
        return not any(a <= h <= a * w for a, w in islands)

    result = scan_max_step(Oracle(holds), 1e-4, 5e-2, ratio=ratio, resolution=resolution)
    check_safe(result, holds)
    if result["safe_step"] is not None and result["smallest_failing_step"] is not None:
        assert result["gap"] <= resolution


def test_the_ends_of_the_range():
    fails_at_low = scan_max_step(Oracle(lambda h: h > 2e-4), 1e-4, 5e-2)
    assert fails_at_low["safe_step"] is None and fails_at_low["smallest_failing_step"] == 1e-4
    assert "find_max_step.low" in fails_at_low["note"]
    assert fails_at_low["chaotic_band"] and fails_at_low["runs"] == len(max_step_grid(1e-4, 5e-2, 1.25))
    holds_all = scan_max_step(Oracle(lambda h: True), 1e-4, 5e-2)
    assert holds_all["safe_step"] == 5e-2 and holds_all["smallest_failing_step"] is None
    assert "find_max_step.high" in holds_all["note"]


def test_grid_and_refinement_density():
    grid = max_step_grid(1e-4, 5e-2, 1.25)
    assert grid[0] == 1e-4 and grid[-1] == 5e-2 and grid == sorted(set(grid))
    assert all(b / a <= 1.25 * 1.001 for a, b in zip(grid, grid[1:]))
    assert all(h == float(f"{h:.4g}") for h in grid)                       # the numbers shown are the ones run
    fine = refinement_steps(0.006939, 0.008674, 0.01)
    steps = [0.006939] + fine + [0.008674]
    assert all(1 < b / a <= 1.01 for a, b in zip(steps, steps[1:]))
    assert len(fine) == 24 and refinement_steps(1.0, 1.005, 0.01) == []


def test_find_max_step_with_an_injected_evaluator_writes_the_record(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n'
                     "[find_max_step]\nlow = 1e-3\nhigh = 2e-2\nratio = 1.5\nresolution = 0.02\n")
    lines = []
    result = find_max_step(load_study(study, BUILTIN), tmp_path / "out", log=lines.append,
                           evaluate=Oracle(example2_like))
    check_safe(result, example2_like)
    assert (result["low"], result["high"], result["ratio"], result["resolution"]) == (1e-3, 2e-2, 1.5, 0.02)
    written = json.loads((tmp_path / "out" / "max_step.json").read_text())
    assert written == json.loads(json.dumps(result))
    assert len(written["evaluations"]) == written["runs"] == len(lines)
    assert (tmp_path / "out" / "points.csv").read_text().count("\n") == written["runs"] + 1


MAX_STEP_STUDY = f"""
scenario = "{SCENARIOS / 'example1.toml'}"
[run]
stop = 0.5
decimation = 100
[find_max_step]
low = 4e-3
high = 2e-2
ratio = 1.5
resolution = 0.05
"""


def test_find_max_step_on_example1(tmp_path, built_fmus, capsys):
    """The real loop: the safe step keeps the funnel when run on its own, the smallest failing step
    does not, and a second scan runs nothing again."""
    study = tmp_path / "maxstep.toml"
    study.write_text(MAX_STEP_STUDY)
    out = tmp_path / "ms"
    assert main(["sweep", str(study), "--find-max-step", "--out", str(out), "--workers", "2"]) == 0
    printed = capsys.readouterr().out
    result = json.loads((out / "max_step.json").read_text())
    safe, failing = result["safe_step"], result["smallest_failing_step"]
    assert 4e-3 <= safe < failing <= 2e-2 and result["gap"] <= 0.05
    held = {e["step"]: e["funnel_held"] for e in result["evaluations"]}
    assert all(held[h] for h in held if h <= safe) and not held[failing]
    assert {"grid", "refine"} == {e["phase"] for e in result["evaluations"]}
    assert f"safe step (every step tried up to it keeps the funnel): {safe:g} s" in printed
    assert f"{result['runs']} runs (0 already done)" in printed
    scenario = str(SCENARIOS / "example1.toml")
    common = ["--stop", "0.5", "--quiet", "--no-figures", "--decimation", "100"]
    assert main(["run", scenario, "--step", repr(safe), "--out", str(tmp_path / "safe")] + common) == 0
    assert main(["run", scenario, "--step", repr(failing), "--out", str(tmp_path / "fail")] + common) == 3
    stamps = {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/summary.json")}
    assert main(["sweep", str(study), "--find-max-step", "--out", str(out), "--quiet"]) == 0
    again = json.loads((out / "max_step.json").read_text())
    assert again["reused"] == again["runs"] == result["runs"] and again["safe_step"] == safe
    assert {p: p.stat().st_mtime_ns for p in (out / "points").glob("*/summary.json")} == stamps


@pytest.mark.parametrize("table, key, words", [
    ("low = 1e-4\nhigh = 5e-2\ndigits = 2\n", "find_max_step.digits", "ratio"),
    ("ratio = 1.0\n", "find_max_step.ratio", "(1, 10]"),
    ("ratio = 1.001\n", "find_max_step.ratio", "at most 200"),
    ("resolution = 0.0\n", "find_max_step.resolution", "[0.002, 0.5]"),
    ("resolution = 0.002\nratio = 3.0\n", "find_max_step.resolution", "at most 200"),
    ("low = 1e-2\nhigh = 1e-3\n", "find_max_step.high", "greater than low"),
    ("low = -1e-3\n", "find_max_step.low", "must be > 0"),
    ("low = \"small\"\n", "find_max_step.low", "finite number"),
    ("steps = 3\n", "find_max_step", "steps"),
])
def test_bad_find_max_step_tables_are_one_line_errors(tmp_path, capsys, table, key, words):
    path = tmp_path / "bad.toml"
    path.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n[find_max_step]\n{table}')
    assert main(["sweep", str(path), "--find-max-step", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert key in err and words in err, err


class EffortOracle:
    """The funnel holds up to 0.03 s; max |v| grows with the step; criteria_held as a study bounding
    max |v| by ``bound`` would judge it (None: a study without criteria, no such key)."""

    def __init__(self, bound=None):
        self.bound = bound

    def __call__(self, steps):
        rows = []
        for h in steps:
            row = {"step": h, "status": "ok" if h < 0.03 else "bound_violated", "funnel_held": h < 0.03,
                   "max_bound_ratio": 0.3 + 20 * h, "max_abs_v": 4.0 + 1e4 * h * h, "max_abs_aleph": 2.0 + 100 * h}
            if self.bound is not None:
                row["criteria_held"] = row["status"] == "ok" and row["max_abs_v"] <= self.bound
                row["criteria_failed"] = "; ".join(([] if row["status"] == "ok" else [f"run {row['status']}"])
                                                   + (["max_abs_v"] if row["max_abs_v"] > self.bound else []))
            rows.append(row)
        return rows


def test_a_tight_criterion_lowers_the_safe_step():
    loose = scan_max_step(EffortOracle(), 1e-4, 5e-2)
    tight = scan_max_step(EffortOracle(bound=5.0), 1e-4, 5e-2)      # max |v| <= 5: h <= 0.01
    assert loose["safe_step"] < 0.03 <= loose["smallest_failing_step"]
    assert tight["safe_step"] < 0.0101 and tight["smallest_failing_step"] > 0.0099 and tight["gap"] <= 0.01
    assert tight["safe_step"] < loose["safe_step"]
    by_step = {e["step"]: e for e in tight["evaluations"]}
    assert by_step[tight["smallest_failing_step"]]["funnel_held"]        # failed on the criterion alone


def test_max_step_json_says_what_failed_and_the_scan_figure_is_written(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(f'scenario = "{SCENARIOS / "example2.toml"}"\n[criteria]\nmax_abs_v = 5.0\n'
                     "[find_max_step]\nlow = 1e-3\nhigh = 5e-2\nratio = 1.5\nresolution = 0.02\n")
    out = tmp_path / "out"
    result = find_max_step(load_study(study, BUILTIN), out, quiet=True, evaluate=EffortOracle(bound=5.0))
    written = json.loads((out / "max_step.json").read_text())
    assert written["criteria"] == {"max_abs_v": 5.0}
    assert written["failed_at_smallest_failing_step"] == ["max_abs_v"]
    for e in written["evaluations"]:
        expected = ([] if e["step"] < 0.03 else ["funnel"]) + (["max_abs_v"] if e["max_abs_v"] > 5.0 else [])
        assert e["failed"] == expected, e
        assert e["criteria_held"] == (e["step"] < 0.03 and e["max_abs_v"] <= 5.0)
    assert result["safe_step"] < 0.0101
    assert written["written"] == ["max_step.json", "points.csv"] + (["points.parquet"] if (out / "points.parquet")
                                                                     .exists() else []) + ["max_step.png"]
    assert (out / "max_step.png").stat().st_size > 20000
    with open(out / "points.csv") as f:
        header = f.readline().strip().split(",")
    assert header[-3:] == ["funnel_held", "criteria_held", "criteria_failed"]
