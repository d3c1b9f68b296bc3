"""pptc design on the shipped plants and the two plants of the design issue (a motor-driven link, a
flexible joint): the starting design's search, then its scenario through the FMU co-simulation on the
nominal plant and on a +-30 % hysteresis Monte Carlo (batch engine, fresh draws), beside the paper's law
with the same k, r and today's scaling (g_i = 1, iota_c times g_n, no limit compensation).

Usage: python bench/design_plants.py [--draws N] [--stop T] [--only NAME]

Prints one markdown row per plant and law: status of the FMU run, max |e1|/edge, max |v| commanded
and applied, saturated_fraction, v's total variation per second, and the share of the Monte Carlo
that held (status ok). docs/design.md quotes its output.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PLANTS = {
    "example1": (ROOT / "plant/examples/example1.toml", ["controller.yr_amplitude=0.35"]),
    "example2": (ROOT / "plant/examples/example2.toml", ["controller.yr_amplitude=0.4"]),
    "example4": (ROOT / "scenarios/plants/example4.toml", ["controller.yr_amplitude=0.35"]),
    "arm": (ROOT / "scenarios/plants/arm.toml", ["controller.yr_amplitude=0.5"]),
    "arm_limited": (ROOT / "scenarios/plants/arm_limited.toml", ["controller.yr_amplitude=0.5"]),
    "gains3": (ROOT / "scenarios/plants/gains3.toml", ["controller.yr_amplitude=0.35"]),
    "motor_link (E)": (ROOT / "scenarios/plants/motor_link.toml",
                       ["controller.yr_amplitude=0.5", "controller.w1=0.5", "controller.w2=0.04", "controller.w3=1"]),
    "flexible_joint (F)": (ROOT / "scenarios/plants/flexible_joint.toml",
                           ["controller.yr_amplitude=0.3", "controller.yr_frequency=2", "controller.w2=0.02",
                            "controller.w3=1"]),
}


def _pptc(*args):
    return subprocess.run([sys.executable, "-m", "pptc.cli", *args], capture_output=True, text=True)


def _paper_law(scenario: Path, out: Path) -> Path:
    """The design's scenario with the paper's law: g_i = 1, iota_c * g_n, no compensation."""
    data = tomllib.loads(scenario.read_text())
    params = data["instances"]["controller"]["parameters"]
    n = sum(1 for key in params if key.startswith("k") and key[1:].isdigit())
    gn = float(params.get(f"g{n}", 1.0))
    text = scenario.read_text()
    lines = []
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if key.startswith("g") and key[1:].isdigit() or key in ("limits_known", "v_min", "v_max", "v_rate_max"):
            continue
        lines.append(line)
        if line.strip() == "[instances.controller.parameters]":
            lines.append(f"iota_c = {3.1635 * gn!r}")
    out.write_text("\n".join(lines) + "\n")
    return out


def _study(scenario: Path, folder: Path, draws: int) -> Path:
    path = folder / f"mc-{scenario.stem}.toml"
    path.write_text(f'name = "mc"\nscenario = "{scenario.name}"\n[run]\nengine = "batch"\n[[montecarlo]]\n'
                    f"samples = {draws}\nseed = 7\n" + "".join(
                        f'[[montecarlo.axis]]\nparameter = "plant.{p}"\nlow = 0.7\nhigh = 1.3\nrelative = true\n'
                        for p in ("hbar", "iota", "Lambda")))
    return path


def _row(name, law, scenario: Path, folder: Path, draws: int) -> str:
    run = folder / f"run-{scenario.stem}"
    _pptc("run", str(scenario), "--out", str(run), "--force", "--no-figures", "--no-report", "--quiet")
    s = json.loads((run / "summary.json").read_text())
    mc = folder / f"mc-out-{scenario.stem}"
    _pptc("sweep", str(_study(scenario, folder, draws)), "--out", str(mc), "--quiet", "--no-report")
    rows = list(csv.DictReader(open(mc / "points.csv", newline=""))) if (mc / "points.csv").exists() else []
    held = sum(r["status"] == "ok" for r in rows)

    def f(key, spec=".3g"):
        value = s.get(key)
        return "-" if value is None else format(value, spec)
    return (f"| {name} | {law} | {s['status']} | {f('max_bound_ratio')} | {f('max_abs_v')} | {f('max_abs_v_applied')} | "
            f"{f('saturated_fraction')} | {f('v_total_variation_per_s')} | {held} of {len(rows)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--draws", type=int, default=32)
    parser.add_argument("--stop", type=float, default=20.0)
    parser.add_argument("--only", action="append")
    args = parser.parse_args()
    print("| plant | law | status | max abs(e1)/edge | max abs(v) | max abs(v) applied | saturated | v TV /s | "
          "Monte Carlo held |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="pptc-bench-design-") as tmp:
        folder = Path(tmp)
        for name, (plant, sets) in PLANTS.items():
            if args.only and name.split()[0] not in args.only:
                continue
            scenario = folder / f"{name.split()[0]}.toml"
            started = time.monotonic()
            done = _pptc("design", str(plant), "--out", str(scenario), "--stop", str(args.stop),
                         *[x for s in sets for x in ("--set", s)])
            searched = time.monotonic() - started
            design_line = done.stdout.strip().splitlines()[-2] if done.stdout.strip() else done.stderr.strip()
            print(f"| {name} | search ({searched:.1f} s, exit {done.returncode}) | {design_line} |||||||")
            print(_row(name, "design", scenario, folder, args.draws))
            print(_row(name, "paper's law, iota_c g_n", _paper_law(scenario, folder / f"paper-{scenario.name}"),
                       folder, args.draws))


if __name__ == "__main__":
    main()
