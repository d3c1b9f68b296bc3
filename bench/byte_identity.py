"""Are the shipped examples' outputs the same bytes in two trees? results.csv and every PNG, compared.

Usage: python bench/byte_identity.py [--before SPEC] [--after SPEC] [--keep DIR] [EXAMPLE ...]

SPEC is a source folder or a git revision (``bench/trees.py``); ``--before`` defaults to 565c453
(the tree before the figures and results were reworked), ``--after`` to ``HEAD``. Each tree builds its FMUs into a
folder of its own and runs ``pptc run scenarios/<example>.toml`` (default: example1 .. example4,
figures included) into a folder of its own; then every results.csv and PNG file of one is compared
with the other's, byte for byte. Prints one line per example and exits 1 if anything differs.
Not a timing: run it when a change must keep the outputs (a refactoring, a speed mechanism).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from before_after import compare_outputs  # noqa: E402
from trees import build, check_tree, make_tree, tree_env  # noqa: E402

EXAMPLES = ("example1", "example2", "example3", "example4")


def run(tree: Path, env: dict, example: str, out: Path) -> None:
    subprocess.run([sys.executable, "-m", "pptc.cli", "run", f"scenarios/{example}.toml", "--out", str(out),
                    "--force", "--quiet"], cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("examples", nargs="*", default=list(EXAMPLES))
    ap.add_argument("--before", default="565c453")
    ap.add_argument("--after", default="HEAD")
    ap.add_argument("--keep", type=Path, help="make the trees and run folders here (default: a temporary folder)")
    args = ap.parse_args(argv)
    tmp = args.keep or Path(tempfile.mkdtemp(prefix="pptc-byte-identity-"))
    tmp.mkdir(parents=True, exist_ok=True)
    trees = {}
    for key, spec in (("before", args.before), ("after", args.after)):
        tree, label = make_tree(spec, tmp, f"tree-{key}")
        env = tree_env(tree, tmp / f"fmus-{key}", tmp / f"extract-{key}")
        check_tree(tree, env)
        build(tree, env)
        trees[key] = (tree, env, label)
    failed = 0
    for example in args.examples:
        outs = {key: tmp / f"out-{key}" / example for key in trees}
        for key, (tree, env, _) in trees.items():
            run(tree, env, example, outs[key])
        differ = compare_outputs(outs["before"], outs["after"])
        n_png = len(list(outs["after"].glob("*.png")))
        print(f"{example}: results.csv and {n_png} PNGs " + ("byte-identical" if not differ else
                                                               f"DIFFER: {', '.join(differ)}"))
        failed += bool(differ)
    print(f"{trees['after'][2]} against {trees['before'][2]}: {len(args.examples) - failed} of {len(args.examples)} "
          f"examples byte-identical")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
