"""Plant step time: the description-generated right-hand side against the hand-unrolled classes it replaced.

The baseline is the unrolled ``rhs`` of the former ``Example1Model`` / ``DuffingHolmesModel``
(typed here, the same arithmetic), stepped by the same ``HystereticPlant.step`` (RK4). Both are
timed interleaved, several rounds; medians and the ratio generated/baseline are printed, and the
states are checked to be bit-identical.

    python bench/plant_step.py [--rounds 7] [--steps 20000]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pptc.plant import BacklashHysteresis, HystereticPlant, make_model  # noqa: E402


class _Unrolled:
    """The former hand-written models (eqs. 81, 82), kept here only as the benchmark's baseline."""

    def __init__(self, name):
        model = make_model(name)
        self.name, self.title, self.order, self.max_substep = model.name, model.title, model.order, model.max_substep
        self.disturbance = (0.7, 0.04, 0.1) if name == "example1" else (0.4, 0.01)
        self.rhs = self._rhs1 if name == "example1" else self._rhs2

    def _rhs1(self, t, x, aleph):
        st = math.sin(t)
        d1, d2, d3 = self.disturbance
        x1, x2, x3 = x
        return [x2 - 1.5 * x1 + d1 * st, x3 - x1 + d2 * st, aleph - 50.0 * x3 + d3 * st]

    def _rhs2(self, t, x, aleph):
        st = math.sin(t)
        d1, d2 = self.disturbance
        x1, x2 = x
        return [x2 + d1 * st, aleph - 2.0 * x1 - x2 - x1 * x1 * x1 + d2 * st]


def _time(model, steps, h=1e-3):
    plant = HystereticPlant(model, BacklashHysteresis())
    start = time.perf_counter()
    for k in range(steps):
        plant.set_input(5.0 * math.sin(k * h * 3.0))
        plant.step(k * h, h)
    return (time.perf_counter() - start) / steps * 1e6, plant.x


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--steps", type=int, default=20000)
    args = parser.parse_args()
    print(f"plant step (set_input + RK4 step), us per step, median of {args.rounds} interleaved rounds "
          f"of {args.steps} steps")
    print("| plant | generated from the description | hand-unrolled (before) | ratio |")
    print("|---|---|---|---|")
    for name in ("example1", "example2"):
        gen, old = [], []
        for _ in range(args.rounds):
            g, xg = _time(make_model(name), args.steps)
            o, xo = _time(_Unrolled(name), args.steps)
            assert xg == xo, "generated and hand-written plants differ"
            gen.append(g)
            old.append(o)
        mg, mo = statistics.median(gen), statistics.median(old)
        ratios = statistics.median([a / b for a, b in zip(gen, old)])
        print(f"| {name} | {mg:.2f} | {mo:.2f} | {ratios:.3f} |")


if __name__ == "__main__":
    main()
