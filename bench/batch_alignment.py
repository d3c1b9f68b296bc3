"""Whether the block kernel's speed depends on where its arrays land: numpy's allocations against arrays
placed at fixed offsets from a 4096-byte boundary.

Usage: python bench/batch_alignment.py [--points P] [--steps S] [--rounds N] [--offsets W,RING,REC]

One problem of Example 2's Monte Carlo (P points, default 512, S steps, default 2000) run by
``pptc.batch.run_kernel._run_blocks`` in this process, N rounds (default 12, the order turned each round)
of each placement: ``numpy``, the arrays as ``np.zeros`` gives them (what the engine does), and
``placed``, the block's rows ``W``, the RMS ring and the recorded rows ``REC`` each starting at its byte
offset past a 4096-byte boundary (default 0, 1024, 2048). CPU time per point and step of the kernel
(``time.process_time``), median (min..max); every run gives the same running sums (checked).
"""

from __future__ import annotations

import argparse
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
from pptc.batch import kernel, run_kernel  # noqa: E402
from pptc.plant import parse_description  # noqa: E402

ZEROS = np.zeros


def placed(count: int, offset: int, dtype=float) -> np.ndarray:
    """``count`` zeros starting ``offset`` bytes past a 4096-byte boundary."""
    raw = ZEROS(count * 8 + 8192, dtype=np.uint8)
    start = (-raw.ctypes.data) % 4096 + offset
    return raw[start:start + count * 8].view(dtype)


def run(setup, offsets=None) -> tuple[float, np.ndarray]:
    """One run of the problem: (ns per point-step, the running sums); ``offsets``: (W, RING, REC) or None."""
    p, module, inputs, SH, TT, label = setup
    w_size, rec_rows = module.W_ROWS * run_kernel.WIDTH, run_kernel.recorded_rows(p.steps, p.decimation)

    def zeros(shape, dtype=float):
        if offsets is None or dtype is not float:
            return ZEROS(shape, dtype=dtype)
        if isinstance(shape, int) and shape == w_size:
            return placed(shape, offsets[0])
        if isinstance(shape, int) and shape % run_kernel.WIDTH == 0:
            return placed(shape, offsets[1])
        if isinstance(shape, tuple) and len(shape) == 2 and shape[1] == rec_rows:
            return placed(shape[0] * shape[1], offsets[2]).reshape(shape)
        return ZEROS(shape, dtype=dtype)

    run_kernel.np.zeros = zeros
    try:
        began = time.process_time()
        out = run_kernel._run_blocks(module, p, inputs, SH, TT, np.full(p.size, p.steps + 1, dtype=np.int64), label)
        return (time.process_time() - began) / p.size / p.steps * 1e9, out.MET
    finally:
        run_kernel.np.zeros = ZEROS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=512)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--offsets", default="0,1024,2048")
    args = ap.parse_args()
    offsets = tuple(int(v) for v in args.offsets.split(","))
    p = dataclasses.replace(problem("study-montecarlo-example2.toml", args.points), steps=args.steps)
    desc = parse_description(p.description, p.description_name)
    inputs = run_kernel._Inputs(p, desc)
    SH, TT = run_kernel._time_arrays(p, desc, inputs)
    setup = (p, kernel.block_kernels(p.order, p.m, desc, p.compensated), inputs, SH, TT, run_kernel._labels(p)[0])
    reference = run(setup)[1]
    results: dict = {"numpy": [], "placed": []}
    for r in range(args.rounds):
        for name in (("numpy", "placed") if r % 2 == 0 else ("placed", "numpy")):
            ns, sums = run(setup, None if name == "numpy" else offsets)
            assert np.array_equal(sums, reference), name
            results[name].append(ns)
    for name, values in results.items():
        print(f"{name:8s} {statistics.median(values):6.1f} ns per point-step ({min(values):.1f}..{max(values):.1f})")


if __name__ == "__main__":
    main()
