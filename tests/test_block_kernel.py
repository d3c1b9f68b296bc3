"""The compiled block kernel (pptc.batch.run_kernel, pptc.batch.block_source) on its own.

``tests/test_batch_engine.py`` compares it with the FMU engine to the bit. Here, without FMUs: its
lanes are independent (cutting a chunk into other blocks gives the same bits), linked points end as
the numpy path (:mod:`pptc.batch.loop`) ends them, also when a label does not fit in one block, and
it agrees with the numpy path to rounding on points that leave the funnel at different steps.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pptc.batch import kernel, run_kernel
from pptc.batch.loop import _Loop, _run
from pptc.config.scenario import load_scenario
from pptc.config.study import load_study
from pptc.fmubuild import BUILTIN_NAMES
from pptc.studies.batch_points import batch_setup, group_points
from pptc.studies.check import check_parameters
from pptc.studies.points import point_spec

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

pytestmark = pytest.mark.skipif(not kernel.available(), reason="numba missing or PPTC_BATCH_KERNELS=0")


def _problem(study_name: str, size: int, steps: int, linked=None):
    """The first group of ``size`` points of a shipped study (its points repeated), cut to ``steps``."""
    study = load_study(SCENARIOS / study_name, BUILTIN_NAMES)
    points = study.points(check_parameters(study, BUILTIN_NAMES).nominal)
    specs = [dataclasses.replace(point_spec(study, points[i % len(points)], Path("/nonexistent")), id=str(i))
             for i in range(size)]
    scenario = load_scenario(study.scenario_path, BUILTIN_NAMES)
    problems, _ = group_points(batch_setup(scenario), scenario, specs)
    p = dataclasses.replace(problems[0], steps=steps)
    return p if linked is None else dataclasses.replace(p, linked=[linked(i) for i in range(p.size)])


def _numpy(p) -> dict:
    with np.errstate(all="ignore"):
        return _run(_Loop(p))


@pytest.fixture(scope="module")
def gains():
    """Example 4's gains study over 2.5 s: some points leave the funnel, at different steps."""
    return _problem("study-example4-gains.toml", 60, 2500)


@pytest.fixture(scope="module")
def ring():
    """Example 1's robustness study at h = 5 ms over 12 s: the RMS window (2000 points) is a ring that
    wraps, and 3 points leave the funnel after it wrapped (at step 2170)."""
    return dataclasses.replace(_problem("study-robustness-example1.toml", 60, 2400), step=0.005)


@pytest.mark.parametrize("case", ["gains", "ring"])
def test_other_blocks_give_the_same_bits(case, request, monkeypatch):
    p = request.getfixturevalue(case)
    whole = run_kernel.run_whole(p)
    statuses = {e["status"] for e in whole.values()}
    assert {"ok", "bound_violated"} <= statuses, statuses
    monkeypatch.setattr(run_kernel, "POINTS", 7)          # blocks of 7 points: lanes leave at other places
    assert run_kernel.run_whole(p) == whole


@pytest.mark.parametrize("case", ["gains", "ring"])
def test_points_agree_with_the_numpy_path(case, request):
    p = request.getfixturevalue(case)
    kernel_ends, numpy_ends = run_kernel.run_whole(p), _numpy(p)
    assert set(kernel_ends) == set(numpy_ends) == set(range(p.size))
    for i, end in kernel_ends.items():
        other = numpy_ends[i]
        assert (end["status"], end["steps"], end["t_end"]) == (other["status"], other["steps"], other["t_end"]), i
        for name, value in end["metrics"].items():
            if value is None or other["metrics"][name] is None:
                assert value == other["metrics"][name], (i, name)
            elif end["status"] == "ok":
                assert value == pytest.approx(other["metrics"][name], rel=1e-9, abs=1e-12), (i, name)


@pytest.mark.parametrize("group, points", [(5, 256), (12, 7)])
def test_linked_points_stop_at_their_labels_first_failure(gains, monkeypatch, group, points):
    """Labels of ``group`` points; blocks of ``points`` (7: a label spans two blocks and runs again)."""
    monkeypatch.setattr(run_kernel, "POINTS", points)
    p = dataclasses.replace(gains, linked=[i // group for i in range(gains.size)])
    alone, linked = run_kernel.run_whole(gains), run_kernel.run_whole(p)
    stopped = 0
    for label in range(-(-p.size // group)):
        members = range(label * group, min(p.size, (label + 1) * group))
        failures = [alone[i]["steps"] for i in members if alone[i]["status"] != "ok"]
        for i in members:
            if not failures or alone[i]["steps"] == min(failures):
                assert linked[i] == alone[i], i                  # its own end, to the bit
            else:
                stopped += 1
                assert (linked[i]["status"], linked[i]["steps"]) == ("stopped", min(failures)), i
    assert stopped > 0
    numpy_ends = _numpy(p)
    assert [(e["status"], e["steps"]) for e in linked.values()] == \
        [(numpy_ends[i]["status"], numpy_ends[i]["steps"]) for i in linked]


def test_the_frequencies_of_many_rows_are_each_rows_own():
    from pptc.batch.metrics import dominant_frequencies
    from pptc.results.metrics import dominant_frequency

    rng = np.random.default_rng(3)
    for size in (15, 33, 501, 1002):
        rows = np.cumsum(rng.normal(size=(40, size)), axis=1) + np.sin(0.7 * np.arange(size))
        rows[3, -1], rows[4] = np.nan, 2.0              # a row not finite, a constant row (no peak)
        expected = [dominant_frequency(row, 0.01, 0.5) for row in rows]
        assert dominant_frequencies(rows, 0.01, 0.5) == expected
        assert expected[3] is None and (size < 32 or expected[0] is not None)
    assert dominant_frequencies(np.zeros((2, 100)), 0.01, 1e9) == [None, None]


def test_the_object_file_and_numbas_own_jit_give_the_same_bits(gains, tmp_path, monkeypatch):
    """The process that compiles the kernel writes its object file and links it; a later one links
    it too; where the link fails, numba's own JIT of the same function runs, with the same bits; an
    object file that is not the one written (its hash) is not linked."""
    import hashlib

    from pptc.batch import native
    from pptc.plant import parse_description

    monkeypatch.setattr(kernel, "_cache_folder", lambda: tmp_path)
    monkeypatch.setattr(kernel, "_LOADED", {})
    desc = parse_description(gains.description, gains.description_name)
    name = kernel.KERNEL_PREFIX + hashlib.sha256(kernel.block_module_text(gains.order, gains.m, desc).encode()
                                                 ).hexdigest()[:20]
    assert isinstance(kernel.block_kernels(gains.order, gains.m, desc), native.NativeBlock)
    assert sorted(p.suffix for p in tmp_path.glob(f"{name}.*")) == [".json", ".o", ".py"]
    linked = run_kernel.run_whole(gains)
    monkeypatch.setattr(kernel, "_LOADED", {})
    monkeypatch.setattr(kernel, "load_native", lambda folder, name: None)       # compile again ...
    monkeypatch.setattr(native, "load_native", lambda folder, name: None)       # ... and the link fails
    assert run_kernel.run_whole(gains) == linked
    monkeypatch.undo()
    obj = next(tmp_path.glob(f"{name}.*.o"))
    assert native.load_native(tmp_path, name) is not None
    data = bytearray(obj.read_bytes())
    data[len(data) // 2] ^= 0xFF                                                 # one byte changed
    obj.write_bytes(bytes(data))
    assert native.load_native(tmp_path, name) is None
