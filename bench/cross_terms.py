"""The cross terms of backstepping (``controller.cross_terms``, docs/equations.md, section 9): measured, not
assumed. Each design below runs through the FMU co-simulation on its nominal plant and on draws of its
hysteresis (hbar, iota, Lambda each a factor in [0.7, 1.3], seed 7), once with the paper's law (no cross
term) and once with ``cross_terms = true``, everything else the same.

Usage: python bench/cross_terms.py [--draws N] [--workers W] [--only NAME]

Prints one markdown row per design and law: the share of points that held (status ok), the worst max
|e1|/edge of those that held, max |v| and v's total variation per second (medians over the points), and the
median time at which the others broke. docs/equations.md, section 9, quotes its output.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DESIGNS = {
    "Example 1 (the paper's design)": "example1.toml",
    "Example 2 (the paper's design)": "example2.toml",
    "arm (g2 = 4)": "arm.toml",
    "motor-driven link E (pptc design)": "motor-link-design.toml",
    "flexible joint F (pptc design)": "flexible-joint.toml",
}


def _study(folder: Path, scenario: str, draws: int, cross: bool) -> Path:
    path = folder / f"{Path(scenario).stem}-{'cross' if cross else 'paper'}.toml"
    text = [f'name = "{path.stem}"', f'scenario = "{ROOT / "scenarios" / scenario}"', "[run]", 'engine = "fmu"',
            "decimation = 10"]
    if cross:
        text += ["[run.parameters]", '"controller.cross_terms" = true']
    text += ["[[montecarlo]]", f"samples = {draws}", "seed = 7"]
    for p in ("hbar", "iota", "Lambda"):
        text += ["[[montecarlo.axis]]", f'parameter = "plant.{p}"', "low = 0.7", "high = 1.3", "relative = true"]
    path.write_text("\n".join(text) + "\n")
    return path


def _row(name: str, law: str, points: Path) -> str:
    rows = list(csv.DictReader(open(points, newline="")))
    held = [r for r in rows if r["status"] == "ok"]
    broke = [float(r["t_end"]) for r in rows if r["status"] != "ok" and r["t_end"]]

    def med(key, of):
        vals = [float(r[key]) for r in of if r[key] not in ("", None)]
        return f"{statistics.median(vals):.3g}" if vals else "-"
    worst = f"{max(float(r['max_bound_ratio']) for r in held):.3g}" if held else "-"
    return (f"| {name} | {law} | {len(held)} of {len(rows)} | {worst} | {med('max_abs_v', rows)} | "
            f"{med('v_total_variation_per_s', rows)} | {f'{statistics.median(broke):.3g} s' if broke else '-'} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", default=None)
    args = ap.parse_args()
    print("| design | law | held | worst max abs(e1)/edge (held) | max abs(v), median | v TV /s, median | "
          "the others broke at (median) |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="pptc-cross-") as tmp:
        for name, scenario in DESIGNS.items():
            if args.only and args.only not in name:
                continue
            for cross in (False, True):
                study = _study(Path(tmp), scenario, args.draws, cross)
                out = Path(tmp) / f"out-{study.stem}"
                done = subprocess.run([sys.executable, "-m", "pptc.cli", "sweep", str(study), "--out", str(out),
                                       "--workers", str(args.workers), "--no-figures", "--no-report", "--quiet"],
                                      capture_output=True, text=True)
                if not (out / "points.csv").exists():
                    print(f"| {name} | {'cross terms' if cross else 'paper'} | failed: {done.stderr.strip()[:200]} |")
                    continue
                print(_row(name, "with cross terms" if cross else "the paper's (none)", out / "points.csv"),
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
