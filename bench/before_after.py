"""The whole `pptc run scenarios/example1.toml` (figures included) of two or more source trees, interleaved.

Usage: python bench/before_after.py [N] [--before SPEC ...] [--after SPEC] [--keep DIR]

SPEC is a source folder or a git revision of this repository (unpacked with ``git archive REV | tar
-x -C tmpdir``, see ``bench/trees.py``); ``--before`` may be given several times (default
``52e8f32``), ``--after`` defaults to ``HEAD`` (the committed tree, not the working files, which
someone else may be editing). Each tree runs with ``cwd`` = the tree and ``PYTHONPATH`` = the tree
(``python -m pptc.cli`` imports that tree, also in its child processes), its own ``PPTC_FMU_DIR``
(built first, outside the timing) and its own ``PPTC_EXTRACT_DIR``; one untimed run of each
tree warms its caches. Then N rounds (default 7), each running every tree once, the order turned
each round.

Prints, per tree, the medians (and min-max) of the whole command's wall time, its CPU time (user +
system of the command and the children it waited for: ``os.wait4``) and the loop's ``wall_s``
from summary.json; per before-tree, the medians (and min-max) of the run-by-run ratios
after/before, each ratio taken between the two runs of one round. Last, whether results.csv and
the PNG files of the last round are byte-identical between the after-tree and each before-tree
(``cmp``).
"""

from __future__ import annotations

import argparse
import filecmp
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from trees import build, check_tree, make_tree, run_example1, tree_env  # noqa: E402

QUANTITIES = (("wall", "whole command wall s"), ("cpu", "whole command CPU s"), ("loop", "loop wall_s"))


def _spread(values) -> str:
    return f"{min(values):.3f}-{max(values):.3f}"


def compare_outputs(a: Path, b: Path) -> list[str]:
    """Files of results.csv and the PNGs that differ (or are missing) between run folders ``a`` and ``b``."""
    names = ["results.csv"] + sorted({p.name for p in a.glob("*.png")} | {p.name for p in b.glob("*.png")})
    return [n for n in names if not ((a / n).is_file() and (b / n).is_file()
                                     and filecmp.cmp(a / n, b / n, shallow=False))]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("n", nargs="?", type=int, default=7, help="rounds (default 7)")
    ap.add_argument("--before", action="append", help="a source folder or git revision (repeatable; default 52e8f32)")
    ap.add_argument("--after", default="HEAD", help="a source folder or git revision (default HEAD)")
    ap.add_argument("--keep", type=Path, help="make the trees and run folders here (default: a temporary folder)")
    args = ap.parse_args(argv)
    tmp = args.keep or Path(tempfile.mkdtemp(prefix="pptc-before-after-"))
    tmp.mkdir(parents=True, exist_ok=True)
    specs = {"after": args.after} | {f"before {i + 1}": s for i, s in enumerate(args.before or ["52e8f32"])}
    trees, labels, envs = {}, {}, {}
    for key, spec in specs.items():
        tag = key.replace(" ", "")
        trees[key], labels[key] = make_tree(spec, tmp, f"tree-{tag}")
        envs[key] = tree_env(trees[key], tmp / f"fmus-{tag}", tmp / f"extract-{tag}")
        check_tree(trees[key], envs[key])
        build(trees[key], envs[key])                       # outside the timing
        run_example1(trees[key], envs[key], tmp / f"out-{tag}")   # warm-up: extraction, bytecode, page cache
    got = {key: {q: [] for q, _ in QUANTITIES} for key in specs}
    keys = list(specs)
    for r in range(args.n):
        for key in keys[r % len(keys):] + keys[:r % len(keys)]:
            wall, cpu, loop = run_example1(trees[key], envs[key], tmp / f"out-{key.replace(' ', '')}")
            for q, v in zip(("wall", "cpu", "loop"), (wall, cpu, loop)):
                got[key][q].append(v)
    print(f"Example 1, whole `pptc run scenarios/example1.toml` (figures included), {args.n} interleaved rounds")
    print(f"{'tree':34} " + " ".join(f"{title:>24}" for _, title in QUANTITIES))
    for key in keys:
        cells = [f"{statistics.median(got[key][q]):7.3f} ({_spread(got[key][q])})" for q, _ in QUANTITIES]
        print(f"{key + ': ' + labels[key]:34} " + " ".join(f"{c:>24}" for c in cells))
    for key in keys[1:]:
        ratios = {q: [a / b for a, b in zip(got["after"][q], got[key][q])] for q, _ in QUANTITIES}
        cells = [f"{statistics.median(ratios[q]):.3f} ({_spread(ratios[q])})" for q, _ in QUANTITIES]
        print(f"{'ratio after / ' + key:34} " + " ".join(f"{c:>24}" for c in cells))
    for key in keys[1:]:
        differ = compare_outputs(tmp / "out-after", tmp / f"out-{key.replace(' ', '')}")
        n_png = len(list((tmp / "out-after").glob("*.png")))
        print(f"after vs {key} ({labels[key]}): results.csv and {n_png} PNGs "
              + ("byte-identical" if not differ else f"DIFFER: {', '.join(differ)}"))


if __name__ == "__main__":
    main()
