"""pptc.sweep and pptc.tune: the command line's options as keywords, the same files as the command,
the tables as numpy arrays (and pandas), one PptcError naming the argument for bad input, and results
that show themselves in Jupyter."""

import csv
from pathlib import Path

import numpy as np
import pytest

import pptc
from pptc.cli import main
from pptc.errors import InputError

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

STUDY = f"""
name = "api-study"
scenario = "{SCENARIOS / 'example2.toml'}"
[run]
stop = 1.0
decimation = 10
[[sweep]]
name = "k1"
[[sweep.axis]]
parameter = "controller.k1"
values = [1.0, 2.0, 3.0]
"""

TUNE = f"""
name = "api-tune"
scenario = "{SCENARIOS / 'example2.toml'}"
seed = 1
[run]
stop = 1.0
decimation = 10
[[tune]]
parameter = "controller.k1"
low = 0.2
high = 20.0
scale = "log"
[objective]
rms_e1_last_10s = 1.0
[robustness]
samples = 2
seed = 1
[[robustness.axis]]
parameter = "plant.iota"
low = 0.8
high = 1.2
relative = true
[budget]
evaluations = 15
population = 5
"""


def _table(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_sweep_writes_what_the_command_writes_and_gives_the_table_as_arrays(built_fmus, tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    api = pptc.sweep(tmp_path / "study.toml", out=tmp_path / "api", workers=2)
    assert main(["sweep", str(tmp_path / "study.toml"), "--out", str(tmp_path / "cli"), "--workers", "2",
                 "--quiet"]) == 0
    files = {p.relative_to(tmp_path / "api").as_posix() for p in (tmp_path / "api").rglob("*") if p.is_file()}
    assert files == {p.relative_to(tmp_path / "cli").as_posix() for p in (tmp_path / "cli").rglob("*") if p.is_file()}
    assert "report.html" in files and api.report_problem is None
    assert _table(tmp_path / "api" / "points.csv") == _table(tmp_path / "cli" / "points.csv")
    assert len(api) == 3 and api.engine == "fmu" and api.name == "api-study" and api.out_dir == tmp_path / "api"
    assert api["controller.k1"].dtype == float and list(api["controller.k1"]) == [1.0, 2.0, 3.0]
    assert api["funnel_held"].dtype == bool and api.held == int(api["funnel_held"].sum())
    assert np.all(api["max_bound_ratio"] > 0)
    frame = api.to_pandas()
    assert list(frame["point"]) == list(api["point"]) and frame.shape == (3, len(api.header))
    html = api._repr_html_()
    assert "Study api-study" in html and "3 points (fmu engine)" in html and "data:image/png;base64," in html
    with pytest.raises(KeyError, match="controller.k2"):
        api["controller.k2"]


def test_sweep_into_a_temporary_folder_and_its_bad_input(built_fmus, tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    scan = pptc.sweep(tmp_path / "study.toml", engine="batch", workers=1)
    assert scan.out_dir is None and len(scan) == 3 and scan.engine == "batch"
    for kwargs, key in (({"workers": 0}, "workers"), ({"engine": "gpu"}, "engine"), ({"figures": "yes"}, "figures"),
                        ({"time_limit": -1}, "time_limit"), ({"scheduler": 5}, "scheduler")):
        with pytest.raises(InputError, match=f"^{key}: "):
            pptc.sweep(tmp_path / "study.toml", **kwargs)
    with pytest.raises(InputError, match="study"):
        pptc.sweep(42)
    (tmp_path / "bad.toml").write_text(STUDY.replace("controller.k1", "controller.k9"))
    with pytest.raises(pptc.PptcError, match="k9"):
        pptc.sweep(tmp_path / "bad.toml")


def test_tune_gives_the_designs_as_arrays_and_the_same_files_as_the_command(built_fmus, tmp_path):
    (tmp_path / "tune.toml").write_text(TUNE)
    t = pptc.tune(tmp_path / "tune.toml", out=tmp_path / "api", workers=2, check=False)
    assert main(["tune", str(tmp_path / "tune.toml"), "--out", str(tmp_path / "cli"), "--workers", "2", "--quiet",
                 "--no-check"]) == t.exit_code
    names = {p.name for p in (tmp_path / "api").iterdir()}
    assert names == {p.name for p in (tmp_path / "cli").iterdir()} and "report.html" in names
    with open(tmp_path / "api" / "designs.csv", newline="") as f:
        objective = [float(r["objective"]) for r in csv.DictReader(f)]
    assert np.array_equal(t.designs["objective"], objective)
    assert t.objective == min(objective) and set(t.best) == {"controller.k1"}
    assert t.summary["evaluations"] == len(objective) and t.to_pandas().shape[0] == len(objective)
    assert "Best design controller.k1 = " in t._repr_html_() and t.name == "api-tune" and "Tune api-tune" in t._repr_html_()
    for kwargs, key in (({"evaluations": 0}, "evaluations"), ({"seconds": 0}, "seconds"), ({"check": 1}, "check")):
        with pytest.raises(InputError, match=f"^{key}: "):
            pptc.tune(tmp_path / "tune.toml", **kwargs)


def test_a_run_shows_itself_and_reports_into_its_folder(built_fmus, tmp_path):
    r = pptc.run(SCENARIOS / "example2.toml", stop=0.5, out=tmp_path / "r", figures=False)
    assert isinstance(r, pptc.RunResult) and (tmp_path / "r" / "report.html").is_file() and r.report_problem is None
    html = r._repr_html_()
    assert "Run example2: ok" in html and "The run ended ok at t = 0.5 s" in html and "data:image/png" in html
    again = pptc.load_run(tmp_path / "r")
    assert again._repr_html_() == html
    bare = pptc.run(SCENARIOS / "example2.toml", stop=0.5)
    assert bare.out_dir is None and "Run example2: ok" in bare._repr_html_()


def test_ctrl_c_in_a_sweep_raises_keyboard_interrupt_and_keeps_the_points_done(built_fmus, tmp_path, monkeypatch):
    """Ctrl-C once the first point finished (a KeyboardInterrupt where the pool yields its next row):
    pptc.sweep raises it, the finished point's folder stays, and the same call runs only the others."""
    import pptc.studies.sweep as sweeping

    (tmp_path / "study.toml").write_text(STUDY)
    real = sweeping.execute

    def first_then_ctrl_c(specs, *args, **kwargs):
        yield from real(specs[:1], *args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(sweeping, "execute", first_then_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        pptc.sweep(tmp_path / "study.toml", out=tmp_path / "s", workers=1)
    (kept,) = [p for p in (tmp_path / "s" / "points").iterdir() if (p / "summary.json").is_file()]
    written = (kept / "summary.json").stat().st_mtime_ns
    monkeypatch.setattr(sweeping, "execute", real)
    done = pptc.sweep(tmp_path / "s" / ".." / "study.toml", out=tmp_path / "s", workers=1)
    assert len(done) == 3 and kept.name in set(done["point"])
    assert (kept / "summary.json").stat().st_mtime_ns == written        # not run again
