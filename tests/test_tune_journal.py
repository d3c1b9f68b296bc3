"""``journal.jsonl``: a search resumed from it gives an uninterrupted search's bytes; a torn last line,
a journal of another tuning and a search given a larger budget are handled."""

import json
from pathlib import Path

from pptc.cli import main

from test_tune import SMALL


def _tune(tmp_path, out, *options, text=SMALL, name="t.toml"):
    path = tmp_path / name
    path.write_text(text)
    return main(["tune", str(path), "--out", str(out), "--workers", "1", "--quiet", "--no-check", "--no-figures",
                 *options])


def _summary(out: Path) -> dict:
    return json.loads((out / "tune.json").read_text())


def test_a_torn_last_line_is_dropped_and_the_search_resumes_from_the_batches_before(tmp_path):
    out = tmp_path / "out"
    assert _tune(tmp_path, out) in (0, 3)
    first = {n: (out / n).read_bytes() for n in ("tuned.toml", "designs.csv", "best.csv")}
    lines = (out / "journal.jsonl").read_bytes().split(b"\n")[:-1]
    assert len(lines) >= 4                      # the fingerprint, the baseline and the generations
    last = _summary(out)["evaluations"]
    held = sum(len(json.loads(line)["values"]) for line in lines[2:-1])
    (out / "journal.jsonl").write_bytes(b"\n".join(lines[:-1]) + b"\n" + lines[-1][:len(lines[-1]) // 2])
    (out / "tune.json").unlink()
    assert _tune(tmp_path, out) in (0, 3)
    assert {n: (out / n).read_bytes() for n in first} == first
    s = _summary(out)
    assert s["resumed"]["designs"] == held < last and not s["resumed"]["set_aside"]
    assert (out / "journal.jsonl").read_bytes().split(b"\n")[:-1] == lines      # written again, whole


def test_a_journal_of_another_tuning_is_set_aside(tmp_path):
    out = tmp_path / "out"
    assert _tune(tmp_path, out) in (0, 3)
    head = (out / "journal.jsonl").read_bytes().split(b"\n", 1)[0]
    assert _tune(tmp_path, out, text=SMALL.replace("seed = 5", "seed = 6", 1)) in (0, 3)
    s = _summary(out)
    assert s["resumed"] == {"designs": 0, "set_aside": True} and s["seed"] == 6
    assert (out / "journal.jsonl").read_bytes().split(b"\n", 1)[0] != head
    alone = tmp_path / "alone"
    assert _tune(tmp_path, alone, text=SMALL.replace("seed = 5", "seed = 6", 1), name="u.toml") in (0, 3)
    assert (out / "designs.csv").read_bytes() == (alone / "designs.csv").read_bytes()


def test_a_larger_budget_goes_on_from_the_journal_as_one_search(tmp_path):
    out, whole = tmp_path / "out", tmp_path / "whole"
    assert _tune(tmp_path, out, "--evaluations", "12") in (0, 3)
    shorter = _summary(out)["evaluations"]
    assert _tune(tmp_path, out, "--evaluations", "30") in (0, 3)
    assert _summary(out)["resumed"]["designs"] == shorter
    assert _tune(tmp_path, whole, "--evaluations", "30") in (0, 3)
    assert _summary(whole)["evaluations"] > shorter
    assert (out / "designs.csv").read_bytes() == (whole / "designs.csv").read_bytes()


def test_another_tunings_folder_is_cleared_and_its_checks_are_never_reused(tmp_path):
    """The check's points are named by tuned.toml's path, not its values: a folder that held another
    tuning (or another result) has its check run again, for the tuned.toml it now holds."""
    import csv

    def ratios(out):
        with open(out / "check" / "points.csv") as f:
            return [r["max_bound_ratio"] for r in csv.DictReader(f)]

    other = SMALL.replace("seed = 5", "seed = 6", 1)
    out, alone = tmp_path / "out", tmp_path / "alone"
    for folder, text, name in ((out, SMALL, "t.toml"), (alone, other, "u.toml")):
        path = tmp_path / name
        path.write_text(text)
        assert main(["tune", str(path), "--out", str(folder), "--workers", "1", "--quiet", "--no-figures"]) in (0, 3)
    first = ratios(out)
    assert first != ratios(alone)                       # two tunings, two tuned designs: two checks
    assert main(["tune", str(tmp_path / "u.toml"), "--out", str(out), "--workers", "1", "--quiet",
                 "--no-figures"]) in (0, 3)
    assert _summary(out)["resumed"]["set_aside"]
    assert ratios(out) == ratios(alone)
    assert (out / "tuned.toml").read_bytes().split(b"\n", 1)[1] == (alone / "tuned.toml").read_bytes().split(b"\n", 1)[1]
