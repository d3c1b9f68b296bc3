"""What the small speed mechanisms save, part by part, in CPU time: each with it and without it, side by side.

Usage: python bench/parts.py [--repeat N] [--run DIR]

The whole-command bench (``bench/mechanisms.py``) turns a mechanism off and times the whole
``pptc run``; on a shared machine its run-by-run differences spread over +-20 % and cannot
resolve a mechanism worth a few per cent. This script times the part a mechanism acts on, in one
process (``time.process_time``), with and without it, interleaved, medians of N (default 7):

- **kept columns** (``pptc.results.writer.ResultsWriter(keep=...)``): writing Example 1's 50,001
  rows while keeping the analysis columns, against writing them without and reading the same
  columns back from results.csv (``read_columns``) as a run without the mechanism does;
- **observer one sum** (``Observer.row_holds_connections``, removed in b6a1abf for what this
  measured): the second sum over the connected values at every point that the flag saved
  (Example 1: 4 connected values), 50,001 times;
- **plant codegen** (``plant/codegen.advance_source``): Example 1's plant advanced 50,000 steps of
  1 ms by its generated RK4, against the generic ``rk4_advance`` with the generated right-hand side.

The run folder of a ``pptc run scenarios/example1.toml`` (``--run``, default: made first, without
figures, in a temporary folder) gives the rows and the plant's inputs. Each part's saving is
printed in seconds and in per cent of that run's CPU time (``summary.json``'s ``wall_s`` is the
loop; the whole command's CPU time is measured by ``bench/before_after.py``).
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _example1_run(out: Path) -> Path:
    if not (out / "results.csv").is_file():
        subprocess.run([sys.executable, "-m", "pptc.cli", "run", str(ROOT / "scenarios/example1.toml"), "--out",
                        str(out), "--force", "--quiet", "--no-figures"], check=True, cwd=ROOT)
    return out


def _rows(run: Path) -> tuple[list[str], list[tuple]]:
    with open(run / "results.csv", newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        return header, [tuple(float(x) for x in row) for row in reader]


def kept_columns(run: Path, header, rows):
    """(with, without): CPU seconds to write the rows and have the analysis columns."""
    from pptc.fmubuild import VARIANTS
    from pptc.config.scenario import load_scenario
    from pptc.results.writer import ResultsWriter, read_columns
    from pptc.runner.outcome import analysis_names

    names = analysis_names(load_scenario(ROOT / "scenarios/example1.toml", [v.name for v in VARIANTS]))
    tmp = Path(tempfile.mkdtemp(prefix="pptc-parts-"))

    def one(keep: bool) -> float:
        t = time.process_time()
        writer = ResultsWriter(tmp, header[1:], numeric=True, keep=names if keep else ())
        for row in rows:
            writer.add(row)
        writer.close()
        columns = writer.kept_columns(names) if keep else read_columns(writer.path, names, writer.rows)[0]
        assert set(names) <= set(columns)
        return time.process_time() - t

    return one(True), one(False)


def observer_sum(header, rows):
    """(with, without): CPU seconds of the per-point work the flag saves (the connected values' sum)."""
    import operator

    slots = [header.index(n) for n in ("plant.x1", "plant.x2", "plant.x3", "controller.v")]
    pick = operator.itemgetter(*slots)

    def one(second_sum: bool) -> float:
        t = time.process_time()
        for row in rows:
            if second_sum:
                total = sum(pick(row))
                if total - total != 0.0:
                    raise AssertionError("a non-finite connected value in Example 1")
        return time.process_time() - t

    return one(False), one(True)


def plant_codegen(header, rows):
    """(with, without): CPU seconds to advance Example 1's plant 50,000 steps at its recorded aleph."""
    from pptc.plant.integrate import rk4_advance
    from pptc.plant.models import example_description

    desc = example_description("example1")
    advance, rhs = desc.make_advance(), desc.make_rhs()
    aleph = [row[header.index("plant.aleph")] for row in rows[:-1]]
    x0 = [rows[0][header.index(f"plant.x{i}")] for i in (1, 2, 3)]

    def one(generated: bool) -> float:
        x, t = list(x0), time.process_time()
        for k, a in enumerate(aleph):
            x = advance(k * 1e-3, x, a, 1e-3, 1) if generated else rk4_advance(rhs, k * 1e-3, x, a, 1e-3, 1)
        return time.process_time() - t

    return one(True), one(False)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--run", type=Path, help="an Example 1 run folder (default: made first)")
    args = ap.parse_args(argv)
    run = _example1_run(args.run or Path(tempfile.mkdtemp(prefix="pptc-parts-run-")) / "example1")
    header, rows = _rows(run)
    parts = {"kept columns": lambda: kept_columns(run, header, rows),
             "observer one sum": lambda: observer_sum(header, rows),
             "plant codegen": lambda: plant_codegen(header, rows)}
    print(f"{os.cpu_count()} cores; {len(rows)} rows of Example 1; {args.repeat} interleaved rounds, CPU seconds")
    got = {name: [] for name in parts}
    for _ in range(args.repeat):
        for name, part in parts.items():
            got[name].append(part())
    for name, runs in got.items():
        with_, without = (statistics.median(r[i] for r in runs) for i in (0, 1))
        saved = [b - a for a, b in runs]
        print(f"{name:18} with {with_:.3f} s, without {without:.3f} s; saves {statistics.median(saved):.3f} s "
              f"({min(saved):.3f}..{max(saved):.3f})")


if __name__ == "__main__":
    main()
