"""Work a tuning cannot bound: a generation beyond :data:`pptc.config.tune.MAX_GENERATION_POINTS` is
refused before anything runs, and ``seconds`` holds within a generation (the designs evaluated kept)."""

import csv
import json
import time
from pathlib import Path

import pytest

from pptc.cli import main
from pptc.config.tune import MAX_GENERATION_POINTS, generation_size, load_tune
from pptc.errors import ScenarioError
from pptc.fmubuild import BUILTIN_NAMES

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

TUNING = f'''name = "bounds"
scenario = "{SCENARIOS / 'example2.toml'}"
seed = 5
[run]
stop = STOP
decimation = 10
[[tune]]
parameter = "controller.k1"
low = 0.5
high = 50.0
scale = "log"
[[tune]]
parameter = ["controller.r1", "controller.r2"]
low = 0.05
high = 5.0
scale = "log"
[objective]
rms_e1_last_10s = 1.0
max_abs_v = 1e-4
[robustness]
samples = SAMPLES
seed = 2
[[robustness.axis]]
parameter = "plant.iota"
low = 0.7
high = 1.3
relative = true
[budget]
evaluations = 100000
population = POPULATION
'''


def _tuning(tmp_path, population, samples, stop=2.0):
    path = tmp_path / "t.toml"
    path.write_text(TUNING.replace("POPULATION", str(population)).replace("SAMPLES", str(samples))
                    .replace("STOP", repr(stop)))
    return path


@pytest.mark.parametrize("population, samples", [(10_000, 100_000), (25, 3_900), (5_000, 21)])
def test_a_generation_beyond_the_bound_is_refused_in_one_line_before_anything_runs(tmp_path, capsys,
                                                                                    population, samples):
    designs = generation_size(population, 2)        # rounded up to a multiple of the two tuned values
    assert designs * samples > MAX_GENERATION_POINTS
    path = _tuning(tmp_path, population, samples)
    with pytest.raises(ScenarioError) as info:
        load_tune(path, BUILTIN_NAMES)
    assert info.value.key == "budget.population" and f"{designs * samples} points" in str(info.value)
    began = time.monotonic()
    assert main(["tune", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert time.monotonic() - began < 30
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "budget.population" in err and "robustness.samples" in err
    assert not (tmp_path / "out").exists()


def test_a_generation_at_the_bound_is_accepted(tmp_path):
    # 26 designs (25 rounded up to two tuned values) x 3846 draws = 99,996 points: within the bound
    tune = load_tune(_tuning(tmp_path, 25, 3_846), BUILTIN_NAMES)
    assert generation_size(tune.population, len(tune.parameters)) * 3_846 <= MAX_GENERATION_POINTS


def test_the_time_budget_holds_within_a_generation_and_keeps_what_it_evaluated(tmp_path, capsys):
    """A first generation of 60 designs on 64 draws of 20 s takes several seconds on two workers;
    with --seconds 1 the search stops inside it, and what it evaluated is written."""
    path = _tuning(tmp_path, 60, 64, stop=20.0)
    out = tmp_path / "out"
    began = time.monotonic()
    code = main(["tune", str(path), "--out", str(out), "--workers", "2", "--seconds", "1", "--no-check",
                 "--no-figures"])
    wall = time.monotonic() - began
    assert code in (0, 3)
    summary = json.loads((out / "tune.json").read_text())
    assert summary["stopped"] == "seconds" and summary["generations"] == 0
    assert 1 <= summary["evaluations"] < 60
    assert "within generation 0" in summary["note"] and f"{summary['evaluations']} of its 60" in summary["note"]
    assert summary["note"] in capsys.readouterr().out
    with open(out / "designs.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == summary["evaluations"] and all(r["generation"] == "0" for r in rows)
    # the budget counts from the search's start: the first chunk (waited for whatever the budget) and
    # the workers' start are the most it is over by, not a generation
    assert summary["search_s"] < 1 + 10 and wall < 60


def test_the_longest_time_budget_waits_as_no_budget_and_gives_the_same_designs(tmp_path):
    """A budget far away (the largest a time limit may be) is waited for in bounded pieces, and the
    finer chunks of a timed search change no design's value."""
    from pptc.config.tomlfile import MAX_TIME_LIMIT_S

    from test_tune import SMALL

    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    outs = [tmp_path / "untimed", tmp_path / "timed"]
    codes = [main(["tune", str(path), "--out", str(outs[0]), "--workers", "2", "--quiet", "--no-check"]),
             main(["tune", str(path), "--out", str(outs[1]), "--workers", "2", "--quiet", "--no-check",
                   "--seconds", repr(float(MAX_TIME_LIMIT_S))])]
    assert codes[0] == codes[1] and codes[0] in (0, 3)
    for name in ("designs.csv", "best.csv", "tuned.toml"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    assert json.loads((outs[1] / "tune.json").read_text())["stopped"] != "seconds"


def test_a_timed_generation_is_cut_between_designs_never_through_one(tmp_path):
    from pptc.studies.batch_points import group_points
    from pptc.studies.tune import TIMED_PARTS, _design_parts, _specs, check_tune

    from test_tune import SMALL

    path = tmp_path / "small.toml"
    path.write_text(SMALL.replace("samples = 3", "samples = 7"))
    ctx = check_tune(load_tune(path, BUILTIN_NAMES), BUILTIN_NAMES)
    designs = [{"controller.k1": 1.0 + d, "controller.r1": 1.0, "controller.r2": 1.0} for d in range(11)]
    problems, refused = group_points(ctx.setup, ctx.scenario, *_specs(ctx, designs))
    assert not refused
    for workers, timed in ((1, False), (2, True), (3, True)):
        parts = _design_parts(problems, workers, timed)
        owners = [{i.split(":")[0] for i in part.ids} for part in parts]
        seen = [d for o in owners for d in o]
        assert len(seen) == len(set(seen)) == 11                # each design in exactly one chunk, whole
        assert sum(part.size for part in parts) == 11 * 7
        assert len(parts) == (min(11, TIMED_PARTS * workers) if timed else 1)
