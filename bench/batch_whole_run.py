"""The batch engine of two trees side by side: the loop per point-step, the whole commands, the first batch.

Usage: python bench/batch_whole_run.py [--before SPEC] [--after SPEC] [--repeat N] [--workers W] [--skip PARTS]

SPEC is a source folder or a git revision (``bench/trees.py``; default ``0c6b2fc``, the engine that
stepped the loop in Python calling per-step kernels, against ``HEAD``). Each tree has its own FMU
folder and kernel cache (``XDG_CACHE_HOME``). N rounds (default 3), the trees' order turned each
round; medians (min..max) and the median of the round-by-round ratios after/before:

- **loop**: in a child process of each tree, one problem run by ``pptc.batch.run_problem`` after an
  untimed run (kernels loaded): CPU time per point and step (``time.process_time``), for Example 2
  (2,000 Monte Carlo points, 2,000 steps) and the order-4 plant of Example 4 (640 points: a tuning
  generation, 2,000 steps);
- **long**, **short**: ``pptc sweep ... --no-figures --quiet`` (and ``--no-report`` where the tree has it) of ``study-montecarlo-example2.toml``
  (10,000 points over 10 s) and of its cut to 200 points over 0.067 s: wall and CPU time (the
  command's and its children's), and the loop's wall (the sum of the rows' ``wall_s``, which share
  each chunk's wall, over the workers), and each tree's whole command over its loop; whether the two
  trees' ``points.csv`` are the same apart from ``wall_s`` (in the columns both have: a metric added
  since the tree before is named, not compared);
- **first**: the short study with an empty kernel cache, so the kernels are compiled (the first
  batch of a new plant), wall time.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from trees import monte_carlo_study, ready_tree, timed  # noqa: E402

LOOPS = (("study-montecarlo-example2.toml", 2000, 2000), ("study-example4-gains.toml", 640, 2000))

CHILD = """
import dataclasses, json, sys, time
sys.path.insert(0, sys.argv[1] + "/bench")
from batch_paths import problem
from pptc.batch import run_problem
p = dataclasses.replace(problem(sys.argv[2], int(sys.argv[3])), steps=int(sys.argv[4]))
run_problem(p.take(range(min(p.size, 300))))
began = time.process_time()
run_problem(p)
print(json.dumps((time.process_time() - began) / p.size / p.steps * 1e9))
"""


def _rows(out: Path) -> list[dict]:
    with open(out / "points.csv", newline="") as f:
        return [{k: v for k, v in row.items() if k not in ("wall_s", "point")} for row in csv.DictReader(f)]


def _same(a: list[dict], b: list[dict]) -> tuple[bool, list]:
    """Whether two tables are the same in the columns both have, and the columns only one has (a
    metric added since the tree before: its columns cannot be compared)."""
    keys_a, keys_b = (set(rows[0]) if rows else set() for rows in (a, b))
    common = keys_a & keys_b
    same = len(a) == len(b) and all({k: x[k] for k in common} == {k: y[k] for k in common} for x, y in zip(a, b))
    return same, sorted(keys_a ^ keys_b)


def _sweep(setup, name: str, out: Path, workers: int, env=None) -> dict:
    tree, _, tree_env_, studies = setup
    args = [sys.executable, "-m", "pptc.cli", "sweep", str(studies[name]), "--out", str(out), "--workers",
            str(workers), "--no-figures", "--quiet"]
    if (Path(tree) / "pptc" / "cli" / "report.py").is_file():
        args.append("--no-report")      # the engine's command: the report's cost is docs/reports.md's
    wall, cpu = timed(args, tree, env or tree_env_)
    with open(out / "points.csv", newline="") as f:
        loop = sum(float(row["wall_s"] or 0.0) for row in csv.DictReader(f)) / workers
    return {"wall": wall, "cpu": cpu, "loop": loop}


def _loop(setup, case) -> float:
    tree, _, env, _ = setup
    name, size, steps = case
    done = subprocess.run([sys.executable, "-c", CHILD, str(tree), name, str(size), str(steps)], cwd=tree, env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _first(setup, tmp: Path, key: str, rnd: int, workers: int) -> float:
    tree, _, env, _ = setup
    cache = tmp / key / f"fresh-cache-{rnd}"
    shutil.rmtree(cache, ignore_errors=True)
    out = _sweep(setup, "short", tmp / key / f"first-{rnd}", workers, {**env, "XDG_CACHE_HOME": str(cache)})
    return out["wall"]


def _show(name: str, unit: str, values: dict) -> None:
    for key, v in values.items():
        print(f"{name:28s} {key:6s} median {statistics.median(v):9.2f} {unit} ({min(v):.2f}..{max(v):.2f})")
    ratios = [a / b for a, b in zip(values["after"], values["before"])]
    print(f"{name:28s} after/before median {statistics.median(ratios):.3f} ({min(ratios):.3f}..{max(ratios):.3f})")


def _setups(args, tmp: Path) -> dict:
    setups = {}
    for key, spec in (("before", args.before), ("after", args.after)):
        tree, label, env = ready_tree(spec, tmp, key)
        setups[key] = (tree, label, env, {name: monte_carlo_study(tree, tmp / key, name == "short") for name in ("long", "short")})
    return setups


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", default="0c6b2fc")
    ap.add_argument("--after", default="HEAD")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--skip", default="", help="comma-separated parts not to run: loop, long, short, first")
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    tmp = Path(tempfile.mkdtemp(prefix="pptc-whole-run-"))
    setups = _setups(args, tmp)
    for key, setup in setups.items():                 # compile and cache the kernels, untimed
        _sweep(setup, "short", tmp / key / "warm", args.workers)
        print(f"{key}: {setup[1]}")
    results: dict = {}
    same = {"long": True, "short": True}
    only: set = set()
    for rnd in range(args.repeat):
        for key in (list(setups) if rnd % 2 == 0 else list(reversed(setups))):
            for case in ([] if "loop" in skip else LOOPS):
                results.setdefault(f"loop {case[0][6:-5]} ns/pt-step", {"before": [], "after": []})[key].append(
                    _loop(setups[key], case))
            for name in [n for n in ("long", "short") if n not in skip]:
                out = tmp / key / f"{name}-{rnd}"
                got = _sweep(setups[key], name, out, args.workers)
                for part in ("wall", "cpu", "loop"):
                    results.setdefault(f"{name} {part} s", {"before": [], "after": []})[key].append(got[part])
            if "first" not in skip:
                results.setdefault("first (compile) wall s", {"before": [], "after": []})[key].append(
                    _first(setups[key], tmp, key, rnd, args.workers))
        for name in [n for n in ("long", "short") if n not in skip]:
            a, b = tmp / "after" / f"{name}-{rnd}", tmp / "before" / f"{name}-{rnd}"
            equal, differ = _same(_rows(a), _rows(b))
            same[name], only = same[name] and equal, only | set(differ)
    for name, values in results.items():
        _show(name, "", values)
    for name in [n for n in ("long", "short") if n not in skip]:
        ratios = {key: [w / max(1e-9, loop) for w, loop in zip(results[f"{name} wall s"][key],
                                                               results[f"{name} loop s"][key])]
                  for key in ("before", "after")}
        print(f"{name}: whole command / its loop: after median {statistics.median(ratios['after']):.2f} "
              f"({min(ratios['after']):.2f}..{max(ratios['after']):.2f}), before "
              f"{statistics.median(ratios['before']):.2f}; points.csv the same apart from wall_s in every round: "
              f"{same[name]}" + (f" (in the columns both trees have; only one has {', '.join(sorted(only))})"
                                 if only else ""))


if __name__ == "__main__":
    main()
