"""What a batch study's command does around its loop (docs/performance.md, "The batch engine"): the
FMUs' up-to-date check through its cache of source hashes, and the overlap of the workers' start and
of the checking and grouping of the points with the loop."""

import pytest


def _old(folder, seconds=60):
    import os
    import time

    past = time.time() - seconds
    for path in [folder, *folder.rglob("*")]:
        os.utime(path, (past, past), follow_symlinks=False)


def _sources(tmp_path, monkeypatch):
    """The plant and fmus sources copied (their times a minute old), the builder pointed at them, the
    cache of source hashes in a folder of the test's, and a count of the hashes computed."""
    import shutil

    from pptc.fmubuild import builder
    from pptc.fmubuild.fmudir import source_folder

    for name in ("plant", "fmus"):
        shutil.copytree(source_folder(name), tmp_path / "src" / name, ignore=shutil.ignore_patterns("__pycache__"))
    _old(tmp_path / "src")
    monkeypatch.setattr(builder, "source_folder", lambda package: tmp_path / "src" / package)
    import time                     # the build code is hashed from the tree: wait while it was just edited
    from pathlib import Path

    newest = max(path.stat().st_mtime for path in Path(builder.__file__).parent.glob("*.py"))
    time.sleep(max(0.0, newest + builder.RACY_S - time.time()))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    computed = []
    digest = builder._digest
    monkeypatch.setattr(builder, "_digest", lambda *a: computed.append(a[:2]) or digest(*a))
    real = builder.source_hash

    def source_hash(*a):            # the hash as the build computes it, not counted
        count = len(computed)
        value = real(*a)
        del computed[count:]
        return value
    return builder, source_hash, computed


def test_the_up_to_date_check_reuses_a_hash_while_no_source_changes(tmp_path, monkeypatch):
    from pptc.fmubuild import builtin_variant

    builder, real, computed = _sources(tmp_path, monkeypatch)
    variant = builtin_variant("PptcPlantExample2")
    first = builder.checked_source_hash(variant)
    assert first == real(variant) and len(computed) == 1 and builder.hash_cache_file().is_file()
    assert builder.checked_source_hash(variant) == first and len(computed) == 1          # from the cache
    assert builder.checked_source_hash(variant, 3) == real(variant, 3) != first          # its own entry
    (tmp_path / "src" / "plant" / "notes.txt").write_text("not a module")               # the folder changed
    assert builder.checked_source_hash(variant) == first and len(computed) == 3


def test_a_changed_source_changes_the_hash_through_the_cache(tmp_path, monkeypatch):
    from pptc.fmubuild import builtin_variant

    builder, real, computed = _sources(tmp_path, monkeypatch)
    variant = builtin_variant("PptcPlantExample2")
    first = builder.checked_source_hash(variant)
    shipped = [path for name, path in builder.hashed_files(variant) if name.startswith("plant/")]
    assert shipped
    text = shipped[-1].read_text()
    shipped[-1].write_text(text.replace("\n", "\n# edited\n", 1))      # same folder entries, new content
    second = builder.checked_source_hash(variant)
    assert second == real(variant) != first
    assert builder.checked_source_hash(variant) == second and len(computed) == 3      # fresh: not cached
    shipped[-1].write_text(text)                                                   # back, the size the same
    assert builder.checked_source_hash(variant) == first


def test_a_cache_that_is_no_cache_is_no_error(tmp_path, monkeypatch):
    from pptc.fmubuild import builtin_variant

    builder, real, computed = _sources(tmp_path, monkeypatch)
    variant = builtin_variant("PptcPlantExample2")
    builder.hash_cache_file().parent.mkdir(parents=True)
    builder.hash_cache_file().write_text("[1, 2")
    assert builder.checked_source_hash(variant) == real(variant)
    assert builder.checked_source_hash(variant) == real(variant) and len(computed) == 1      # written anew


def _monte_carlo(tmp_path, count: int, stop: float):
    import dataclasses

    from pptc.config.scenario import load_scenario
    from pptc.config.study import load_study
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.studies.check import check_parameters
    from pptc.studies.points import point_specs

    study = load_study(SCENARIOS / "study-montecarlo-example2.toml", BUILTIN_NAMES)
    study = dataclasses.replace(study, stop=stop)
    points = study.points(check_parameters(study, BUILTIN_NAMES).nominal)[:count]
    scenario = load_scenario(study.scenario_path, BUILTIN_NAMES).with_overrides(order=study.order)
    return scenario, point_specs(study, points, tmp_path)


SCENARIOS = __import__("pathlib").Path(__file__).resolve().parent.parent / "scenarios"


def test_pieces_cover_the_points_in_order_and_shrink_towards_the_end(tmp_path, monkeypatch, built_fmus):
    from pptc.studies import batch_run

    scenario, specs = _monte_carlo(tmp_path, 3000, 10.0)
    for workers in (2, 3):
        cut = batch_run.pieces(scenario, specs, workers)
        assert [s for piece in cut for s in piece] == specs
        sizes = [len(piece) for piece in cut]
        assert sizes[0] <= batch_run.HEAD and len(cut) > 2 * workers
        assert all(later <= earlier for earlier, later in zip(sizes[1:], sizes[2:]))       # guided
        assert all(size >= batch_run.HEAD for size in sizes[1:-1]) and sizes[1] > sizes[-2]
        assert sizes[1] == -(-(len(specs) - sizes[0]) // (batch_run.SHARE * workers))
    assert batch_run.pieces(scenario, specs, 1) == [specs]
    assert batch_run.pieces(scenario, specs[:100], 2) == [specs[:100]]       # too little work to share
    monkeypatch.setattr(batch_run, "MIN_CHUNK_WORK", 1)
    monkeypatch.setattr(batch_run, "HEAD", 1)
    assert [len(p) for p in batch_run.pieces(scenario, specs[:3], 2)] == [1, 1, 1]


def test_overlapped_pieces_give_the_rows_of_one_chunk_in_this_process(tmp_path, monkeypatch, built_fmus):
    import dataclasses

    from pptc.studies import batch_run
    from pptc.studies.batch_points import batch_setup

    scenario, specs = _monte_carlo(tmp_path, 60, 0.5)
    bad = dataclasses.replace(specs[41], parameters={**specs[41].parameters, "plant.hbar": -1.0})
    specs[41] = bad                                                   # refused, in a later piece
    setup = batch_setup(scenario)
    serial = {r["point"]: r for r in batch_run.batch_rows(setup, scenario, specs, workers=1)()}
    monkeypatch.setattr(batch_run, "MIN_CHUNK_WORK", 1000)           # 60 points x 500 steps
    monkeypatch.setattr(batch_run, "HEAD", 4)                        # a head of 3, then 15, 11, 8, 6, 4, 4, 4, 4, 1
    assert len(batch_run.pieces(scenario, specs, 2)) >= 8
    seen = []
    rows = list(batch_run.batch_rows(setup, scenario, specs, workers=2)(seen.append))
    assert sum(seen) == len(specs) == len(rows)
    overlapped = {r["point"]: r for r in rows}
    assert overlapped[bad.id]["status"] == "error" and "hbar" in overlapped[bad.id]["message"]
    assert set(overlapped) == set(serial)
    for point, row in serial.items():
        assert {k: v for k, v in row.items() if k != "wall_s"} == \
            {k: v for k, v in overlapped[point].items() if k != "wall_s"}


def test_a_large_batch_study_starts_its_workers_before_drawing_and_gives_the_same_table(tmp_path, monkeypatch,
                                                                                        built_fmus):
    import csv
    import dataclasses

    from pptc.config.study import load_study
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.studies import batch_run
    from pptc.studies.sweep import run_study

    study = load_study(SCENARIOS / "study-montecarlo-example2.toml", BUILTIN_NAMES)
    study = dataclasses.replace(study, stop=0.3, blocks=[dataclasses.replace(study.blocks[0], samples=40)])
    assert batch_run.early_pool(study, 2) is None                  # 40 points x 300 steps: nothing to share
    monkeypatch.setattr(batch_run, "MIN_CHUNK_WORK", 1000)
    assert batch_run.early_pool(study, 1) is None and batch_run.early_pool(study, 2, "tcp://nowhere:1") is None
    started = []
    real = batch_run.early_pool
    monkeypatch.setattr(batch_run, "early_pool", lambda *a: started.append(real(*a)) or started[-1])
    tables = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        done = run_study(study, out, workers=workers, quiet=True, figures=False, builtin_fmus=BUILTIN_NAMES)
        assert done.engine == "batch" and len(done.rows) == 40
        with open(out / "points.csv", newline="") as f:
            tables[workers] = [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]
    assert started[0] is None and isinstance(started[1], batch_run.ChunkPool)
    assert tables[1] == tables[2]


def test_lazy_specs_are_made_as_the_pieces_are_used(monkeypatch):
    """A batch study's specs are made when a piece is grouped, not when the study is cut: the first chunk
    leaves before the later points are drawn (pptc.studies.points.LazySpecs, batch_run.pieces)."""
    from types import SimpleNamespace

    from pptc.studies import batch_run
    from pptc.studies.points import LazySpecs

    made = []

    def specs(count):
        for i in range(count):
            made.append(i)
            yield SimpleNamespace(id=f"p{i}", stop=10.0, step=1e-3)

    monkeypatch.setattr(batch_run, "MIN_CHUNK_WORK", 1000)
    lazy = LazySpecs(5000, specs(5000))
    cut = batch_run.pieces(SimpleNamespace(start=0.0), lazy, 2)
    assert len(made) == 1 and sum(len(p) for p in cut) == 5000 and len(cut) > 3
    first = list(cut[0])
    assert len(made) == len(first) and [s.id for s in first] == [f"p{i}" for i in range(len(first))]
    assert [s.id for s in cut[1]][0] == f"p{len(first)}" and len(made) == len(first) + len(cut[1])
    assert lazy[-1].id == "p4999" and len(made) == 5000
    assert [s.id for s in lazy] == [f"p{i}" for i in range(5000)] and lazy[10:12][1].id == "p11"
    with pytest.raises(IndexError):
        lazy[5000]
    eager = [SimpleNamespace(id=f"p{i}", stop=10.0, step=1e-3) for i in range(5000)]
    assert [[s.id for s in p] for p in batch_run.pieces(SimpleNamespace(start=0.0), eager, 2)] == \
        [[s.id for s in p] for p in cut]
