"""What a tuning gave, as the rows docs/design.md and the README quote: `pptc tune` run on each tuning file
given (2 workers, timed as a whole command), then its tune.json and the points of its checks read back.

Usage: python bench/tune_rows.py [--out DIR] [--reuse] TUNING.toml ...

For each tuning one markdown row: the whole command's wall time and the search's (tune.json
``search_s``), why the search stopped, the tuned k and r, and on each check (the tuning draws through the
FMUs, fresh draws on the batch engine, fresh draws through the FMUs) the draws that held, the worst max
|e1|/edge, the largest max |v|, share of points at a limit and v's total variation per second. ``--reuse``
reads a folder an earlier run left instead of tuning again.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

CHECKS = (("check", "FMUs, tuning draws"), ("fresh", "batch, fresh draws"), ("fresh-fmu", "FMUs, fresh draws"))


def _check(folder: Path) -> str:
    path = folder / "points.csv"
    if not path.exists():
        return "-"
    rows = list(csv.DictReader(open(path, newline="")))

    def worst(key):
        values = [float(r[key]) for r in rows if r.get(key) not in ("", None)]
        return f"{max(values):.3g}" if values else "-"
    held = sum(r["status"] == "ok" for r in rows)
    return (f"{held}/{len(rows)} held, worst ratio {worst('max_bound_ratio')}, max abs(v) {worst('max_abs_v')}, "
            f"saturated <= {worst('saturated_fraction')}, v TV <= {worst('v_total_variation_per_s')} /s")


def _row(tuning: Path, out: Path, wall: float | None) -> str:
    if not (out / "tune.json").exists():
        return f"| `{tuning.stem}` | no tune.json in {out} |||"
    summary = json.loads((out / "tune.json").read_text())
    values = summary["best"]["values"]
    ks = [f"{values[k]:.4g}" for k in sorted((k for k in values if k.split(".")[-1].startswith("k")),
                                               key=lambda k: int(k.split(".")[-1][1:]))]
    rs = sorted({f"{v:.4g}" for k, v in values.items() if k.split(".")[-1].startswith("r")})
    whole = "-" if wall is None else f"{wall:.0f} s"
    checks = "; ".join(f"{label}: {_check(out / name)}" for name, label in CHECKS)
    return (f"| `{tuning.stem}` | {whole} (search {summary['search_s']:.0f} s, {summary['stopped']}) | "
            f"k = ({', '.join(ks)}), r = {'/'.join(rs)} | {checks} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tunings", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, default=Path("runs"))
    ap.add_argument("--reuse", action="store_true")
    args = ap.parse_args()
    print("| tuning | whole command | tuned design | checks |")
    print("|---|---|---|---|")
    for tuning in args.tunings:
        out = args.out / tuning.stem
        wall = None
        if not args.reuse:
            started = time.monotonic()
            subprocess.run([sys.executable, "-m", "pptc.cli", "tune", str(tuning), "--out", str(out), "--workers", "2",
                            "--no-report", "--quiet"])
            wall = time.monotonic() - started
        print(_row(tuning, out, wall), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
