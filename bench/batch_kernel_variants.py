"""What each choice of the block kernel buys: variants of it side by side in one process.

Usage: python bench/batch_kernel_variants.py [--rounds N] [--points P] [--steps S] [--study FILE] [--only A,B]

One problem (Example 2's Monte Carlo, or ``--study``'s first group: P points, default 2048, S steps,
default 3000) run by the
block kernel (:mod:`pptc.batch.block_source`) as shipped and in variants, each compiled once before
the timing, then N rounds (default 5) of every variant in turn (the order turned each round): the
median (min..max) CPU time per point and step of the kernel alone (``time.process_time``), and
whether every variant gave the shipped kernel's bits.

- ``shipped``: blocks of 256 points, rows 264 lanes apart (padded), libm's calls in loops of their own;
- ``unpadded``: rows 256 lanes apart (2048 bytes: every other row 4096 bytes apart);
- ``blocks of 512`` (rows 520 apart) and ``blocks of 128`` (rows 136 apart);
- ``fused``: the calls in the loops of the arithmetic around them (fewer, longer loops);
- ``time per lane``: the funnel and the internal reference computed in every lane (their exp and
  sin), not once per step for the block.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from batch_paths import problem  # noqa: E402
from pptc.batch import block_source, kernel, lanes, run_kernel  # noqa: E402
from pptc.plant import parse_description  # noqa: E402


@contextlib.contextmanager
def variant(name: str):
    """The module-level choices of ``name`` set for the block's printing and running."""
    saved = (block_source.WIDTH, block_source.POINTS, run_kernel.WIDTH, run_kernel.POINTS, lanes.calls)
    width, points = {"unpadded": (256, 256), "blocks of 512": (520, 512),
                     "blocks of 128": (136, 128)}.get(name, (block_source.WIDTH, block_source.POINTS))
    block_source.WIDTH = run_kernel.WIDTH = width
    block_source.POINTS = run_kernel.POINTS = points
    if name == "fused":
        lanes.calls = lambda tree: False
    try:
        yield
    finally:
        block_source.WIDTH, block_source.POINTS, run_kernel.WIDTH, run_kernel.POINTS, lanes.calls = saved


VARIANTS = ("shipped", "unpadded", "blocks of 512", "blocks of 128", "fused", "time per lane")


def prepared(p, name: str):
    """(module, inputs, SH, TT) of ``name`` for problem ``p`` (compiled here, outside the timing)."""
    desc = parse_description(p.description, p.description_name)
    with variant(name):
        module = kernel.block_kernels(p.order, p.m, desc)
    inputs = run_kernel._Inputs(p, desc)
    if name == "time per lane":
        inputs.SAME = np.zeros_like(inputs.SAME)
    SH, TT = run_kernel._time_arrays(p, desc, inputs)
    return module, inputs, SH, TT


def timed(p, name: str, ready) -> tuple[float, np.ndarray]:
    module, inputs, SH, TT = ready
    label, _ = run_kernel._labels(p)
    with variant(name):
        began = time.process_time()
        out = run_kernel._run_blocks(module, p, inputs, SH, TT, np.full(p.size, p.steps + 1, dtype=np.int64), label)
        spent = time.process_time() - began
    return spent / p.size / p.steps * 1e9, out.MET


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--points", type=int, default=2048)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--study", default="study-montecarlo-example2.toml", help="a study of scenarios/ (its first group)")
    ap.add_argument("--only", default="", help="comma-separated variants besides shipped (default: all)")
    args = ap.parse_args()
    p = dataclasses.replace(problem(args.study, args.points), steps=args.steps)
    names = ("shipped",) + tuple(n for n in VARIANTS if n != "shipped" and (not args.only or n in args.only.split(",")))
    ready = {name: prepared(p, name) for name in names}
    reference = timed(p, "shipped", ready["shipped"])[1]
    same = {name: np.array_equal(timed(p, name, ready[name])[1], reference) for name in names}
    results = {name: [] for name in names}
    for r in range(args.rounds):
        for name in (names if r % 2 == 0 else tuple(reversed(names))):
            results[name].append(timed(p, name, ready[name])[0])
    base = statistics.median(results["shipped"])
    for name, values in results.items():
        m = statistics.median(values)
        print(f"{name:14s} median {m:6.1f} ns/pt-step ({min(values):.1f}..{max(values):.1f}), "
              f"{m / base:.2f} x shipped; the shipped bits: {same[name]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
