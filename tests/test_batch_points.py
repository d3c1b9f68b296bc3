"""The glue around the batch engine's loop, made faster without changing a byte: a study's points and
their ids (drawn in one call), and points.csv written a column at a time, against the slow ways."""

import csv
import io
import math
import random
from pathlib import Path

import numpy as np
import pytest

from pptc.config.study import Point, parse_study
from pptc.studies.points import table_text

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _csv(columns, rows) -> str:
    text = io.StringIO(newline="")
    w = csv.writer(text)
    w.writerow(columns)
    for row in rows:
        w.writerow(["" if row.get(c) is None else row.get(c) for c in columns])
    return text.getvalue()


VALUES = [0.1, -0.0, 1e-05, 1.5e-07, 1e16, 3, -7, 2 ** 70, float("nan"), float("inf"), True, False, None, "",
          "ok", "a, b", 'say "x"', "two\nlines", "cr\r", np.float64(0.1), np.float64(1e-05), 12.344999999999999]


@pytest.mark.parametrize("seed", range(8))
def test_points_csv_is_what_csv_writer_writes(seed):
    rng = random.Random(seed)
    columns = ["point", "block"] + [f"c{i}" for i in range(6)]
    kinds = [rng.choice(["float", "int", "mixed", "any"]) for _ in columns]
    rows = []
    for _ in range(rng.randint(0, 40)):
        row = {}
        for c, kind in zip(columns, kinds):
            if rng.random() < 0.1:
                continue            # a row without this column
            row[c] = {"float": lambda: rng.uniform(-1e3, 1e3) * 10 ** rng.randint(-12, 20),
                      "int": lambda: rng.randint(-10 ** 6, 10 ** 6),
                      "mixed": lambda: rng.choice([rng.random(), None, float("nan")]),
                      "any": lambda: rng.choice(VALUES)}[kind]()
        rows.append(row)
    assert table_text(columns, rows) == _csv(columns, rows)


def _study(tmp_path, text):
    path = tmp_path / "st.toml"
    path.write_text(f'name = "s"\nscenario = "{SCENARIOS / "example2.toml"}"\n' + text)
    return parse_study(__import__("tomllib").loads(path.read_text()), path)


def _drawn_one_by_one(block):
    rng = np.random.default_rng(block.seed)
    out = []
    for _ in range(block.samples):
        for a in block.axes:
            if a.distribution == "loguniform":
                out.append(float(math.exp(rng.uniform(math.log(a.low), math.log(a.high)))))
            else:
                out.append(float(rng.uniform(a.low, a.high)))
    return out


def test_points_are_drawn_as_one_draw_after_the_other_and_keep_their_ids(tmp_path):
    study = _study(tmp_path, '[run.parameters]\nplant.d1 = 0.5\n'
                   '[[montecarlo]]\nname = "mc"\nsamples = 300\nseed = 11\n'
                   '[[montecarlo.axis]]\nparameter = "plant.hbar"\nlow = 0.7\nhigh = 1.3\nrelative = true\n'
                   '[[montecarlo.axis]]\nparameter = "plant.iota"\nlow = 1e-3\nhigh = 10.0\ndistribution = "loguniform"\n'
                   '[[montecarlo.axis]]\nparameter = ["step", "plant.d2"]\nlow = 1e-3\nhigh = 2e-3\n'
                   '[[sweep]]\nname = "grid"\n[[sweep.axis]]\nparameter = "plant.Lambda"\nvalues = [1, 2.5]\n'
                   '[[sweep.axis]]\nparameter = "step"\nvalues = [1e-3, 5e-4, 2e-3]\nrelative = true\n')
    nominal = {"plant.hbar": 0.3, "step": 1e-3}.get
    points = study.points(nominal)
    assert len(points) == 6 + 300 and [b.kind for b in study.blocks] == ["sweep", "montecarlo"]
    assert [p.coordinates["plant.Lambda"] for p in points[:6]] == [1, 1, 1, 2.5, 2.5, 2.5]
    assert [p.step for p in points[:3]] == [1e-3 * 1e-3, 5e-4 * 1e-3, 2e-3 * 1e-3]
    drawn = [v for p in points[6:] for v in p.coordinates.values()]
    assert drawn == _drawn_one_by_one(study.blocks[1])
    for p in points:
        assert p.id == study.point_id(Point(p.block, p.coordinates, p.parameters, p.step))
    first = points[6]
    assert first.parameters["plant.hbar"] == first.coordinates["plant.hbar (x nominal)"] * 0.3
    assert first.step == first.parameters["plant.d2"] == first.coordinates["step+plant.d2"]
    assert len({p.id for p in points}) == len(points)


def _mc(tmp_path, samples: int, stop: float, engine: str = "batch"):
    return _study(tmp_path, f'[run]\nstop = {stop}\ndecimation = 10\nengine = "{engine}"\n[[montecarlo]]\n'
                  f'samples = {samples}\n[[montecarlo.axis]]\nparameter = "plant.hbar"\nlow = 0.7\nhigh = 1.3\n')


def test_the_refusal_of_too_many_points_follows_from_what_a_point_needs(tmp_path, monkeypatch):
    from pptc.batch import problem
    from pptc.errors import ScenarioError
    from pptc.studies import check

    per_point = problem.point_bytes_of(10_000, 10, 1e-3, True)           # 10 s at 1 ms, every 10th v kept
    assert per_point == 8 * 1002 + problem.POINT_OVERHEAD
    need = check.study_bytes(1000, per_point, 2, problem.CHUNK_BYTES)
    assert need == 1000 * check.STUDY_POINT_BYTES + 2 * 1000 * per_point
    assert check.study_bytes(10 ** 6, per_point, 2, problem.CHUNK_BYTES) == \
        10 ** 6 * check.STUDY_POINT_BYTES + 2 * (problem.CHUNK_BYTES // per_point) * per_point   # a chunk at a time
    monkeypatch.setattr(check, "memory_budget", lambda: need)
    check.check_size(_mc(tmp_path, 1000, 10.0), workers=2)                 # exactly what it needs: taken
    with pytest.raises(ScenarioError) as refused:
        check.check_size(_mc(tmp_path, 1001, 10.0), workers=2)
    assert "montecarlo[0].samples" in str(refused.value) and "1001 points need" in str(refused.value)
    assert f"{per_point} bytes a point" in str(refused.value)
    with pytest.raises(ScenarioError):                                     # longer points: fewer of them
        check.check_size(_mc(tmp_path, 1000, 20.0), workers=2)
    check.check_size(_mc(tmp_path, 1000, 20.0, engine="fmu"), workers=2)   # the FMU engine keeps rows only
    check.check_size(_mc(tmp_path, 1000, 20.0), workers=2, engine="fmu")


def test_the_budget_is_documented_and_bounded_by_the_memory_available():
    from pptc.studies import check

    assert 0 < check.memory_budget() <= check.STUDY_MEMORY


def test_the_engine_asked_for_sets_what_a_point_needs(tmp_path, monkeypatch):
    """A study of the FMU engine run with ``engine="batch"`` is sized for the batch engine's chunks."""
    from pptc.errors import ScenarioError
    from pptc.studies import check, sweep

    study = _mc(tmp_path, 1000, 10.0, engine="fmu")
    monkeypatch.setattr(check, "memory_budget", lambda: 1000 * check.STUDY_POINT_BYTES + 1)
    check.check_size(study, workers=2)                                     # rows only: taken
    with pytest.raises(ScenarioError, match="1000 points need"):
        sweep.run_study(study, tmp_path / "out", workers=2, engine="batch", quiet=True, figures=False)
