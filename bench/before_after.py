"""The whole `pptc run scenarios/example1.toml` (figures included) of two source trees, interleaved.

    python bench/before_after.py [N] [--before DIR] [--after DIR]

DIR defaults: --before /tmp/base-src (make it with `git archive 52e8f32 | tar -x -C /tmp/base-src`),
--after this repository. Each tree runs with its own FMU folder (built first, outside the timing);
prints the medians of N (default 5) alternating runs of the whole command and of its loop (wall_s),
and the medians of the run-by-run ratios.
"""
import argparse
import subprocess, time, statistics, os, json, sys
from pathlib import Path
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("n", nargs="?", type=int, default=5)
parser.add_argument("--before", default="/tmp/base-src")
parser.add_argument("--after", default=str(Path(__file__).resolve().parent.parent))
args = parser.parse_args()
trees = {"before": args.before, "after": args.after}
env = dict(os.environ)
res = {k: [] for k in trees}; loops = {k: [] for k in trees}
for tree in trees.values():   # build once, outside the timing
    subprocess.run([sys.executable, "-m", "pptc.cli", "build", "--quiet"], cwd=tree, env={**env, "PPTC_FMU_DIR": "/tmp/bench-fmus-" + tree.strip("/").replace("/", "_")}, check=True)
for i in range(args.n):
    for name, tree in trees.items():
        out = f"/tmp/pptc-before-after-{i}-{name}"
        t = time.perf_counter()
        p = subprocess.run([sys.executable, "-m", "pptc.cli", "run", "scenarios/example1.toml", "--out", out, "--force", "--quiet"],
                           cwd=tree, env={**env, "PPTC_FMU_DIR": "/tmp/bench-fmus-" + tree.strip("/").replace("/", "_")})
        res[name].append(time.perf_counter() - t)
        loops[name].append(json.load(open(out + "/summary.json"))["wall_s"])
        assert p.returncode == 0
for name in trees:
    print(f"{name}: whole command median {statistics.median(res[name]):.2f} s (runs {', '.join(f'{x:.2f}' for x in res[name])}); loop wall_s median {statistics.median(loops[name]):.2f} s")
print("ratio whole after/before:", round(statistics.median([a / b for a, b in zip(res['after'], res['before'])]), 3))
print("ratio loop after/before:", round(statistics.median([a / b for a, b in zip(loops['after'], loops['before'])]), 3))
