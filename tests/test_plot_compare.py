"""pptc plot and pptc compare on real run folders."""

import csv
from pathlib import Path

import pytest

from pptc.cli import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory, built_fmus):
    base = tmp_path_factory.mktemp("runs")
    dirs = []
    for step in ("1e-3", "5e-3"):
        out = base / f"h{step}"
        assert main(["run", str(SCENARIOS / "example1.toml"), "--stop", "3", "--step", step, "--set",
                     "controller.k1=45", "--out", str(out), "--quiet", "--no-figures"]) == 0
        dirs.append(out)
    return dirs


def test_plot_draws_the_figures_again(two_runs, capsys):
    run = two_runs[0]
    assert not list(run.glob("*.png"))
    assert main(["plot", str(run)]) == 0
    assert {p.name for p in run.glob("*.png")} == {"tracking.png", "error_funnel.png", "states.png", "v_aleph.png",
                                                   "hysteresis_loop.png", "theta_norms.png"}
    assert main(["plot", str(run), "--only", "tracking,error_funnel", "--format", "svg"]) == 0
    assert {p.name for p in run.glob("*.svg")} == {"tracking.svg", "error_funnel.svg"}
    svg = (run / "tracking.svg").read_text()
    assert "dimensionless" in svg or "(s)" in svg                 # svg keeps text as glyph paths with ids
    assert main(["plot", str(run), "--only", "hysteresis_loop", "--format", "pdf"]) == 0
    assert (run / "hysteresis_loop.pdf").read_bytes()[:4] == b"%PDF"


def test_plot_errors_are_one_line(two_runs, tmp_path, capsys):
    assert main(["plot", str(two_runs[0]), "--only", "trackin"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--only trackin" in err and "tracking" in err
    assert main(["plot", str(tmp_path)]) == 2
    assert "not a run folder" in capsys.readouterr().err


def test_compare_prints_and_writes_the_metrics_side_by_side(two_runs, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", *map(str, two_runs), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "h1e-3" in text and "h5e-3" in text and "max |e1|/edge" in text
    assert "RMS e1, last 3 s" in text           # the real window of a 3 s run
    with open(out / "compare.csv") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["metric", "h1e-3", "h5e-3"]
    table = {r[0]: r[1:] for r in rows}
    assert table["step (s)"] == ["0.001", "0.005"] and table["status"] == ["ok", "ok"]
    assert float(table["max |e1|/edge"][0]) != float(table["max |e1|/edge"][1])
    # the parameters are the same (both k1 = 45), so no parameter row
    assert not any(r[0].startswith("controller.") for r in rows)
    assert (out / "compare.png").stat().st_size > 10000
    assert main(["compare", str(two_runs[0])]) == 2


def test_compare_takes_every_loop_of_a_run_with_several(tmp_path, built_fmus, capsys):
    """Example 3 runs MTN and RBF side by side: one run compares its two loops, two runs all four."""
    runs = []
    for step in ("1e-3", "2e-3"):
        out = tmp_path / f"ex3-h{step}"
        assert main(["run", str(SCENARIOS / "example3.toml"), "--stop", "1", "--step", step, "--out", str(out),
                     "--quiet", "--no-figures"]) == 0
        runs.append(out)
    assert main(["compare", str(runs[0]), "--out", str(tmp_path / "one")]) == 0
    with open(tmp_path / "one" / "compare.csv") as f:
        table = {r[0]: r[1:] for r in csv.reader(f)}
    assert table["metric"] == ["MTN", "RBF"]
    import json
    loops = json.loads((runs[0] / "summary.json").read_text())["loops"]
    assert [float(v) for v in table["max |v|"]] == pytest.approx([loops["MTN"]["max_abs_v"],
                                                                  loops["RBF"]["max_abs_v"]], rel=1e-3)
    assert table["max |v|"][0] != table["max |v|"][1]
    assert main(["compare", *map(str, runs), "--out", str(tmp_path / "two")]) == 0
    with open(tmp_path / "two" / "compare.csv") as f:
        header = next(csv.reader(f))
    assert header == ["metric", "ex3-h1e-3: MTN", "ex3-h1e-3: RBF", "ex3-h2e-3: MTN", "ex3-h2e-3: RBF"]
    assert (tmp_path / "two" / "compare.png").stat().st_size > 10000
