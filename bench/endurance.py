"""Endurance: 1,000,000 communication steps of Example 1 (h = 1e-4, 100 s), decimated output.

Usage: python bench/endurance.py [--stop T] [--step H] [--decimation N]

Runs the master on the built FMUs with the scenario's connections and recorded variables, writing
every N-th row to a CSV file as ``pptc run`` does, and reports the resident memory (VmRSS) at 10 %
and at 100 % of the run. At the end, with the instances still alive, it checks the FMU state round
trip: save both FMU states, run 500 steps, restore, run the same 500 steps - outputs must be
identical to the bit - and the same through serialize/deserialize.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop", type=float, default=100.0)
    ap.add_argument("--step", type=float, default=1e-4)
    ap.add_argument("--decimation", type=int, default=100)
    args = ap.parse_args(argv)

    from pptc.fmubuild import VARIANTS
    from pptc.master import Experiment
    from pptc.runner.execute import prepare_run
    from pptc.config.scenario import load_scenario

    sc = load_scenario(ROOT / "scenarios" / "example1.toml", [v.name for v in VARIANTS])
    sc = sc.with_overrides(step=args.step, stop=args.stop)
    prepared = prepare_run(sc, log=lambda *_: None)
    sim, record = prepared.sim, prepared.record
    exp = Experiment(sc.start, sc.stop, sc.step)
    n = exp.steps
    slots = [sim.slot(r) for r in record]
    out = Path(tempfile.mkdtemp(prefix="pptc_endurance_")) / "results.csv"
    marks = {}
    dec = args.decimation

    with open(out, "w") as f:
        write = f.write

        def observer(k, t, vals):
            if k % dec == 0:
                write(",".join(map(repr, [t] + [vals[s] for s in slots])) + "\n")
            if k == n // 10:
                marks["10%"] = rss_mb()
            return False

        t0 = time.perf_counter()
        with sim:
            marks["start"] = rss_mb()
            sim.initialize(exp)
            sim.run(exp, observer)
            marks["100%"] = rss_mb()
            wall = time.perf_counter() - t0
            exact, serialized = _round_trip(sim, exp, slots)
    growth = marks["100%"] - marks["10%"]
    print(f"{n} steps (h = {sc.step:g}, 0..{sc.stop:g} s), every {dec}th row written to {out}")
    print(f"wall time {wall:.1f} s ({n / wall:.0f} steps/s)")
    print(f"resident memory: at start {marks['start']:.1f} MB, at 10 % {marks['10%']:.1f} MB, "
          f"at 100 % {marks['100%']:.1f} MB; growth from 10 % to 100 %: {growth:+.2f} MB "
          f"({'under' if growth < 20 else 'OVER'} the 20 MB limit)")
    print(f"state round trip after the run: get/set {'exact' if exact else 'NOT exact'}, "
          f"serialize/deserialize {'exact' if serialized else 'NOT exact'}")


def _round_trip(sim, exp, slots):
    from pptc.master import Experiment

    t_end = exp.start + exp.steps * exp.step
    more = Experiment(t_end, t_end + 500 * exp.step, exp.step)
    insts = list(sim.instances.values())

    def run500():
        rows = []
        sim.run(more, lambda k, t, vals: rows.append([vals[s] for s in slots]))
        return rows

    states = [i.fmu.getFMUstate() for i in insts]
    first = run500()
    for i, s in zip(insts, states):
        i.fmu.setFMUstate(s)
    second = run500()
    blobs = [i.fmu.serializeFMUstate(s) for i, s in zip(insts, states)]
    restored = [i.fmu.deSerializeFMUstate(b) for i, b in zip(insts, blobs)]
    for i, s in zip(insts, restored):
        i.fmu.setFMUstate(s)
    third = run500()
    for i, s in zip(insts + insts, states + restored):
        i.fmu.freeFMUstate(s)
    return first == second, first == third


if __name__ == "__main__":
    main()
