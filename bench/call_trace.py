"""What the death watch costs the co-simulation loop: Example 1 with it and without it.

Usage: python bench/call_trace.py [--repeat N] [--stop S]

``pptc run`` watches its own death (:mod:`pptc.runner.deathwatch`): the master writes a call code
before every FMU call and the step counter once a point (:mod:`pptc.master.calls`) into shared
memory, and each recorded row is also packed into a shared ring (:mod:`pptc.results.ring`). Without
the watch (the API, study points) the codes go to a plain list.

This script runs Example 1 (``scenarios/example1.toml``, default 10 s, no figures) in one process
through :func:`pptc.runner.run_in_folder`, with ``watch=True`` and ``watch=False``, interleaved, N
rounds (default 9). It prints the medians of the loop thread's CPU time (``time.thread_time``
around :meth:`pptc.master.CoSimulation.run`: the steps, the observer and the rows, not the other
processes on this shared machine) and of the round-by-round ratio; then what one store costs (a
list, the shared memory) and one row packed, and how many stores a step makes, for the share of a
step the trace takes with the watch off.
"""

from __future__ import annotations

import argparse
import dataclasses
import mmap
import os
import statistics
import tempfile
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _loop_cpu(scenario, out: Path, watch: bool) -> float:
    from pptc.master.algorithm import CoSimulation
    from pptc.runner import run_in_folder

    spent, run = [], CoSimulation.run

    def timed(self, *args, **kwargs):
        start = time.thread_time()
        try:
            return run(self, *args, **kwargs)
        finally:
            spent.append(time.thread_time() - start)
    CoSimulation.run = timed
    try:
        outcome = run_in_folder(scenario, out, force=True, figures=False, quiet=True, watch=watch)
    finally:
        CoSimulation.run = run
    assert outcome.status == "ok", outcome.summary["message"]
    return spent[0]


def _store_ns() -> dict:
    from pptc.results.ring import H_ADDED, RING_ROWS, RowRing, row_format

    fd = os.memfd_create("bench", 0)
    os.ftruncate(fd, 4096)
    m = mmap.mmap(fd, 4096)
    base = memoryview(m)
    shared, plain = base.cast("q")[2:4], [0, 0]
    ring = RowRing(row_format(["Real"] * 12), {"results": "", "start": 0.0, "step": 1e-3, "instances": []})
    row = tuple(float(i) for i in range(13))
    pack_into, buffer, at, size, header = ring.putter()
    packed = (f"pack_into(buffer, at + (7 % {RING_ROWS}) * size, *row); header[{H_ADDED}] = 8",  # ResultsWriter.add
              {"pack_into": pack_into, "buffer": buffer, "at": at, "size": size, "header": header, "row": row})
    spaces = {"list store": ("t[0] = 5", {"t": plain}), "shared store": ("t[0] = 5", {"t": shared}),
              "row packed (13 values)": packed}
    out = {name: min(timeit.repeat(stmt, globals=g, number=200_000, repeat=7)) / 200_000 * 1e9
           for name, (stmt, g) in spaces.items()}
    ring.close()
    shared.release()
    base.release()
    m.close()
    os.close(fd)
    return out


def _stores_per_step(scenario) -> int:
    from pptc.runner.prepare import prepare_run

    prepared = prepare_run(scenario, lambda *_: None)
    with prepared.sim as sim:
        ops = sim._compile(sim.plan)
        return len(ops) + len(sim.instances) + 2      # a code per call, 0 before the observer, k


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=9)
    parser.add_argument("--stop", type=float, default=10.0)
    args = parser.parse_args()
    from pptc.fmubuild import BUILTIN_NAMES
    from pptc.config.scenario import load_scenario

    scenario = dataclasses.replace(load_scenario(ROOT / "scenarios" / "example1.toml", BUILTIN_NAMES), stop=args.stop)
    cpu = {True: [], False: []}
    with tempfile.TemporaryDirectory() as tmp:
        _loop_cpu(scenario, Path(tmp) / "warm", False)
        for _ in range(args.repeat):
            for watch in (False, True):
                cpu[watch].append(_loop_cpu(scenario, Path(tmp) / "r", watch))
    steps = round(args.stop / scenario.step)
    for watch in (False, True):
        median = statistics.median(cpu[watch])
        print(f"watch {'on ' if watch else 'off'}: loop CPU {median:.3f} s ({median / steps * 1e6:.1f} us a step), "
              f"median of {args.repeat}")
    ratios = sorted(a / b for a, b in zip(cpu[True], cpu[False]))
    print(f"on/off round by round: median {statistics.median(ratios):.4f} ({ratios[0]:.4f}..{ratios[-1]:.4f})")
    ns, stores = _store_ns(), _stores_per_step(scenario)
    for name, value in ns.items():
        print(f"{name}: {value:.0f} ns")
    step_ns = statistics.median(cpu[False]) / steps * 1e9
    print(f"stores a step: {stores}; with the watch off they take {stores * ns['list store']:.0f} ns "
          f"({stores * ns['list store'] / step_ns:.2%} of a step); on, {stores * ns['shared store']:.0f} ns + a row "
          f"{ns['row packed (13 values)']:.0f} ns ({(stores * ns['shared store'] + ns['row packed (13 values)']) / step_ns:.2%})")


if __name__ == "__main__":
    main()
