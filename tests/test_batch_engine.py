"""The batch engine (:mod:`pptc.batch`) against the FMU engine, the reference, point by point.

For every shipped study the batch engine can run, a few of its points (chosen deterministically,
with a point that violated the bound when the study has one) run on both engines at a short
horizon; random points of Example 2 (hypothesis) too. Both must end the same way (status,
``t_end`` and ``steps``, to the step), with every compared metric within 1e-9 relative
(:func:`pptc.studies.engines.compare_rows`) unless the point blew up, where numpy's last-bit
differences from libm are amplified. A study the batch engine cannot run says why and runs on the
FMU engine. ``bench/batch_vs_fmu.py`` compares whole studies at 10 s.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pptc.fmubuild import BUILTIN_NAMES
from pptc.config.scenario import load_scenario
from pptc.config.study import Point, load_study
from pptc.studies.batch_points import batch_reason, batch_setup
from pptc.studies.batch_run import batch_rows
from pptc.studies.check import check_parameters
from pptc.studies.engines import COMPARED, compare_rows
from pptc.studies.max_step import max_step_grid
from pptc.studies.points import PointSpec, point_spec
from pptc.studies.pool import execute
from pptc.studies.sweep import run_study

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
STUDIES = sorted(SCENARIOS.glob("study-*.toml"))
STOP = 3.0                  # s: past the blow-ups of study-mtn-order-sigma (m = 2, ~1.1 s) and k2 = 8 of example4-gains
TOLERANCE = 1e-9            # relative, points that did not blow up
DIVERGED_TOLERANCE = 1e-6   # relative, points that blew up (measured: up to 2e-8 at 10 s)
CANDIDATES = 30             # of a Monte Carlo study, the first points considered
VIOLATING = {"mtn-order-sigma", "example4-gains", "arm-max-step"}   # studies with bound violations by 3 s


def _scenario(study):
    return load_scenario(study.scenario_path, BUILTIN_NAMES).with_overrides(order=study.order)


def _candidates(study) -> list:
    """The study's points (the first CANDIDATES), or the steps of its --find-max-step grid."""
    points = study.points(check_parameters(study, BUILTIN_NAMES).nominal)[:CANDIDATES]
    if not points and study.max_step:
        ms = study.max_step
        points = [Point("max_step", {"step": h}, {}, h) for h in max_step_grid(ms["low"], ms["high"], ms["ratio"])]
        points = [dataclasses.replace(p, id=study.point_id(p)) for p in points]
    return points


def _batch(scenario, specs) -> dict:
    run = batch_rows(batch_setup(scenario), scenario, specs, workers=1)
    assert not isinstance(run, str), run
    return {row["point"]: row for row in run()}


def _fmu(specs) -> dict:
    return {row["point"]: row for row in execute(specs, 1, None, lambda: None)}


def _pick(specs, rows: dict, count: int = 3) -> list:
    """The first point that violated the bound, the first that blew up, then points spread over the
    rest up to ``count`` (in the study's order)."""
    chosen = []
    for wanted in (lambda r: r["status"] == "bound_violated",
                   lambda r: (r["max_bound_ratio"] or 0.0) > 1.5):
        hit = next((s for s in specs if wanted(rows[s.id]) and s not in chosen), None)
        if hit is not None:
            chosen.append(hit)
    rest = [s for s in specs if s not in chosen]
    need = max(0, count - len(chosen))
    if need and rest:
        chosen += [rest[round(i * (len(rest) - 1) / max(1, need - 1))] for i in range(min(need, len(rest)))]
    return [s for s in specs if s in chosen]


def _exact() -> bool:
    """The batch runs on the compiled kernels (numba, not turned off): it must give the FMUs' bits."""
    from pptc.batch import kernel

    return kernel.available()


def _assert_same(spec, fmu_row: dict, batch_row: dict, exact: bool = False) -> dict:
    """The two rows end alike and agree within the tolerance, or to the bit when ``exact``."""
    c = compare_rows(fmu_row, batch_row)
    where = f"point {spec.id} {spec.parameters} step {spec.step}: fmu {fmu_row['status']} at {fmu_row['t_end']}"
    assert c["status_equal"] and c["t_end_equal"] and c["steps_equal"], f"{where}: {c['mismatches']}"
    assert not c["mismatches"], f"{where}: {c['mismatches']}"
    limit = 0.0 if exact else DIVERGED_TOLERANCE if c["diverged"] else TOLERANCE
    assert c["largest_relative"] <= limit, \
        f"{where}: {c['largest_metric']} differs by {c['largest_relative']:.3g} relative " \
        f"(fmu {fmu_row[c['largest_metric']]!r}, batch {batch_row[c['largest_metric']]!r})"
    return c


@pytest.mark.parametrize("study_file", STUDIES, ids=[p.stem for p in STUDIES])
def test_sampled_points_of_every_study_agree(study_file, built_fmus, tmp_path):
    study = dataclasses.replace(load_study(study_file, BUILTIN_NAMES), stop=STOP)
    scenario = _scenario(study)
    if batch_reason(scenario) is not None:
        pytest.skip(f"the batch engine cannot run it: {batch_reason(scenario)}")
    specs = [point_spec(study, p, tmp_path) for p in _candidates(study)]
    assert specs, f"{study.name}: no points"
    batch = _batch(scenario, specs)                 # every candidate, in one batch: the picked ones among others
    picked = _pick(specs, batch)
    fmu = _fmu(picked)
    assert set(fmu) == {s.id for s in picked}
    for spec in picked:
        _assert_same(spec, fmu[spec.id], batch[spec.id], exact=_exact())
    statuses = {fmu[s.id]["status"] for s in picked}
    if study.name in VIOLATING:
        assert "bound_violated" in statuses, f"{study.name}: no bound_violated point picked ({statuses})"
    assert "ok" in statuses, f"{study.name}: no ok point picked ({statuses})"


EXAMPLE2 = {"hbar": 1.0, "iota": 3.1635, "Lambda": 0.345, "d1": 0.4, "d2": 0.01}


def _relative(name):
    return st.floats(0.5, 1.5).map(lambda f: EXAMPLE2[name] * f)


@settings(max_examples=6, deadline=None)
@given(plant=st.fixed_dictionaries({"hbar": _relative("hbar"), "iota": _relative("iota"),
                                    "Lambda": _relative("Lambda"),
                                    "d1": st.floats(0.0, 3.0).map(lambda f: EXAMPLE2["d1"] * f),
                                    "d2": st.floats(0.0, 3.0).map(lambda f: EXAMPLE2["d2"] * f)}),
       controller=st.fixed_dictionaries({"k1": st.floats(0.5, 20.0), "k2": st.floats(0.5, 20.0),
                                         "r1": st.floats(0.1, 5.0), "r2": st.floats(0.1, 5.0)}))
def test_random_points_of_example2_agree(built_fmus, plant, controller):
    path = SCENARIOS / "example2.toml"
    scenario = load_scenario(path, BUILTIN_NAMES)
    parameters = {f"plant.{k}": v for k, v in plant.items()} | {f"controller.{k}": v for k, v in controller.items()}
    with tempfile.TemporaryDirectory(prefix="pptc-batch-engine-") as tmp:
        spec = PointSpec("random", "hypothesis", {}, parameters, 1e-3, 2.0, "gauss-seidel", 10, False, str(path),
                         str(Path(tmp) / "points" / "random"))
        batch = _batch(scenario, [spec])
        fmu = _fmu([spec])
    _assert_same(spec, fmu["random"], batch["random"], exact=_exact())


def test_compare_rows_finds_what_differs():
    row = {"status": "ok", "t_end": 2.0, "steps": 2000, **{k: 1.0 for k in COMPARED}, "violation_time": None}
    assert compare_rows(row, dict(row)) | {"mismatches": None} == {
        "status_equal": True, "t_end_equal": True, "steps_equal": True, "largest_relative": 0.0,
        "largest_metric": None, "mismatches": None, "diverged": False}
    other = dict(row, status="bound_violated", steps=1999, max_abs_v=1.0 + 1e-6, max_abs_aleph=None,
                 max_bound_ratio=1.25)
    c = compare_rows(dict(row, max_bound_ratio=1.6), other)
    assert (c["status_equal"], c["t_end_equal"], c["steps_equal"], c["diverged"]) == (False, True, False, True)
    assert compare_rows(dict(row, status="bound_violated"), dict(row, status="bound_violated"))["diverged"]
    assert c["largest_metric"] == "max_bound_ratio" and c["largest_relative"] == pytest.approx(0.35 / 1.6)
    assert [m.split(":")[0] for m in c["mismatches"]] == ["status", "steps", "max_abs_aleph"]


def test_a_study_the_batch_engine_cannot_run_says_why_and_runs_on_fmus(built_fmus, tmp_path):
    base = load_study(SCENARIOS / "study-robustness-example2.toml", BUILTIN_NAMES)
    study = dataclasses.replace(base, stop=0.2, order="jacobi", blocks=base.blocks[:1])
    reason = batch_reason(_scenario(study))
    assert reason is not None and "jacobi" in reason
    assert batch_reason(_scenario(base)) is None
    said = []
    done = run_study(study, tmp_path / "out", workers=1, quiet=True, figures=False,
                     known=check_parameters(study, BUILTIN_NAMES), engine="batch", say=said.append)
    assert len(said) == 1 and "\n" not in said[0], said
    assert "FMU engine" in said[0] and "jacobi" in said[0] and study.name in said[0], said
    assert done.engine == "fmu"
    assert len(done.rows) == 5 and all(r["status"] == "ok" and r["t_end"] == pytest.approx(0.2) for r in done.rows)
    assert all((tmp_path / "out" / "points" / r["point"] / "summary.json").is_file() for r in done.rows)


def test_a_batch_study_on_a_dask_cluster_gives_the_same_table(built_fmus, tmp_path):
    """The chunks of a batch study go to Dask workers with --scheduler: the same rows as locally."""
    import csv

    from dask.distributed import LocalCluster

    from pptc.cli import main

    study = tmp_path / "mc.toml"
    study.write_text(f'name = "mc"\nscenario = "{SCENARIOS / "example2.toml"}"\n[run]\nstop = 1.0\nengine = "batch"\n'
                     '[[montecarlo]]\nname = "draws"\nsamples = 12\nseed = 3\n[[montecarlo.axis]]\n'
                     'parameter = "plant.iota"\nlow = 0.7\nhigh = 1.3\nrelative = true\n')
    local, remote = tmp_path / "local", tmp_path / "dask"
    assert main(["sweep", str(study), "--out", str(local), "--quiet", "--no-figures", "--workers", "2"]) == 0
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        assert main(["sweep", str(study), "--scheduler", cluster.scheduler_address, "--out", str(remote),
                     "--quiet", "--no-figures", "--workers", "3"]) == 0

    def rows(folder):
        with open(folder / "points.csv") as f:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]
    assert rows(local) == rows(remote) and len(rows(local)) == 12
    assert not (local / "points").exists()          # the batch engine writes no point folders


@pytest.mark.parametrize("scenario_name, parameters", [
    ("example1.toml", {"controller.approximator": 1, "controller.rbf_centres1": 7, "controller.rbf_centres2": 5,
                       "controller.rbf_centres3": 5, "controller.rbf_half_width1": 1.0,
                       "controller.rbf_half_width2": 0.2, "controller.rbf_half_width3": 1.0}),
    ("example2.toml", {"controller.approximator": 1, "controller.band": 1, "controller.delta": 0.5}),
])
def test_the_rbf_approximator_and_the_asymmetric_band_agree(built_fmus, tmp_path, scenario_name, parameters):
    """The RBF approximator (its basis written out in the compiled kernel, libm's exp on both sides) and the
    asymmetric band, against the FMUs: to the bit on the kernels, to rounding on the numpy path."""
    path = SCENARIOS / scenario_name
    scenario = load_scenario(path, BUILTIN_NAMES)
    specs = [PointSpec(f"p{i}", "rbf", {}, {**parameters, "plant.iota": iota}, 1e-3, 2.0, "gauss-seidel", 10, False,
                       str(path), str(tmp_path / "points" / f"p{i}")) for i, iota in enumerate((2.5, 3.1635, 3.8))]
    batch, fmu = _batch(scenario, specs), _fmu(specs)
    for spec in specs:
        _assert_same(spec, fmu[spec.id], batch[spec.id], exact=_exact())


def test_the_compiled_batch_gives_the_fmus_bits_and_the_numpy_batch_their_rounding(built_fmus, tmp_path, monkeypatch):
    """With numba (a dependency) the batch runs the FMUs' own scalar code compiled: every metric equal
    to the bit; the numpy path (PPTC_BATCH_KERNELS=0, or numba missing) agrees to rounding."""
    from pptc.batch import kernel

    if os.environ.get("PPTC_BATCH_KERNELS") == "0":
        pytest.skip("the kernels are turned off (PPTC_BATCH_KERNELS=0): the numpy path's own job")
    assert kernel.available(), "numba is a dependency: the kernels must be available"
    path = SCENARIOS / "arm-limited.toml"         # input gains, actuator limits: every part of the plant
    scenario = load_scenario(path, BUILTIN_NAMES)
    specs = [PointSpec(f"p{i}", "bits", {}, {"plant.iota": iota, "controller.k1": k1}, 1e-3, 2.0, "gauss-seidel", 10,
                       False, str(path), str(tmp_path / "points" / f"p{i}"))
             for i, (iota, k1) in enumerate(((0.8, 20.0), (1.2, 35.0), (1.0, 0.5)))]
    fmu = _fmu(specs)
    compiled = _batch(scenario, specs)
    monkeypatch.setenv("PPTC_BATCH_KERNELS", "0")
    numpy_rows = _batch(scenario, specs)
    for spec in specs:
        c = compare_rows(fmu[spec.id], compiled[spec.id])
        assert c["status_equal"] and c["t_end_equal"] and c["steps_equal"] and c["largest_relative"] == 0.0, c
        _assert_same(spec, fmu[spec.id], numpy_rows[spec.id])
