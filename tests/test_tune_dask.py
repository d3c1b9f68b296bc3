"""``pptc tune --scheduler``: the generations' chunks run on a Dask cluster (a local one of two worker
processes here), with the files of a local tune of the same seed."""

import json

import pytest

from pptc.cli import main

from test_tune import SMALL

FILES = ("tuned.toml", "designs.csv", "best.csv")


def _tune(tmp_path, out, *options):
    path = tmp_path / "t.toml"
    path.write_text(SMALL)
    return main(["tune", str(path), "--out", str(out), "--quiet", "--no-check", "--no-figures", *options])


def test_a_tune_on_a_dask_cluster_gives_a_local_tunes_files(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    local, timed, remote = tmp_path / "local", tmp_path / "timed", tmp_path / "dask"
    code = _tune(tmp_path, local, "--workers", "1")
    assert code in (0, 3)
    # a time budget cuts each generation finer (at least two chunks per worker, between designs): more chunks
    assert _tune(tmp_path, timed, "--workers", "2", "--seconds", "3000") == code
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        with distributed.get_task_stream(client) as stream:
            assert _tune(tmp_path, remote, "--scheduler", cluster.scheduler_address, "--workers", "2",
                         "--seconds", "3000") == code
        ran = [t for t in stream.data if "run_chunk" in t["key"]]
        workers = {t["worker"] for t in ran}
    summary = json.loads((remote / "tune.json").read_text())
    batches = summary["evaluations"] // 6                # generations of 6 designs (SMALL's population)
    assert len(ran) >= 2 * batches + 1                   # two chunks a generation at least, and the baseline's,
    # ran on the cluster ...
    assert len(workers) == 2                             # ... on both of its workers
    for name in FILES:
        assert (remote / name).read_bytes() == (local / name).read_bytes() == (timed / name).read_bytes(), name
    assert summary["best"] == json.loads((local / "tune.json").read_text())["best"]


def test_a_scheduler_that_cannot_be_reached_is_one_line_before_anything_is_written(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    out = tmp_path / "out"
    assert _tune(tmp_path, out, "--scheduler", "tcp://127.0.0.1:9") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--scheduler tcp://127.0.0.1:9" in err
    assert not (out / "journal.jsonl").exists() and not (out / "designs.csv").exists()
