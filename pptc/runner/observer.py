"""The master's observer during a run: metrics, rows of results.csv, non-finite checks, stop requests."""

from __future__ import annotations

import math
import operator

from ..errors import ResultsWriteError
from ..results.metrics import LoopMetrics

__all__ = ["Observer"]


def _picker(slots: list):
    """``pick(values) -> tuple`` of ``values[s]`` for ``slots`` (one C call)."""
    return operator.itemgetter(*slots) if len(slots) > 1 else (lambda v, s=slots[0]: (v[s],))


class Observer:
    """Called by the master at every communication point (:meth:`__call__`); returns True to stop.

    One sum checks a row for NaN and infinities (a non-finite value makes the sum non-finite; only
    then is each value looked at), and one the connected values at every point.
    """

    def __init__(self, prepared, writer, token, n_steps: int, bar) -> None:
        scenario, sim, record = prepared.scenario, prepared.sim, prepared.record
        self.writer, self.token, self.bar, self.sim = writer, token, bar, sim
        slots = [sim.slot(r) for r in record]
        self.pick = _picker(slots)
        self.real = [i for i, r in enumerate(record) if sim.variable_type(r) == "Real"]
        self.record = record
        self.loops = [LoopMetrics(a.label, {k: sim.slot(v) for k, v in a.signals.items() if isinstance(v, str)},
                                  scenario.step, n_steps=n_steps, limits=getattr(a, "limits", None))
                      for a in scenario.analysis]
        self.updates = [m.update for m in self.loops]
        connected = sorted({src for src, _ in sim.connections})
        self.connected = [(f"{i}.{v}", sim.plan.slots[(i, v)]) for i, v in connected
                          if sim.variable_type(f"{i}.{v}") == "Real"]
        self.connected_values = _picker([s for _, s in self.connected]) if self.connected else None
        self.all_numbers = all(sim.variable_type(r) in ("Real", "Integer", "Boolean", "Enumeration") for r in record)
        self.dec, self.n_steps = scenario.decimation, n_steps
        self.t, self.k = None, -1
        self.non_finite: dict = {}
        self.bad_connection: tuple | None = None        # (variable, value, t)
        self.write_error: ResultsWriteError | None = None

    def __call__(self, k, t, vals) -> bool:
        for update in self.updates:
            update(vals)
        self.t, self.k = t, k
        stop = self.token.reason is not None
        if self.connected_values is not None:
            total = sum(self.connected_values(vals))
            if total - total != 0.0 and self._connected_check(vals, t):
                stop = True
        if k % self.dec == 0 or k == self.n_steps or self.sim.termination is not None or stop:
            row = (t,) + self.pick(vals)
            total = sum(row) if self.all_numbers else self._real_sum(row)
            if total - total != 0.0:
                self._flag(row, t)
            try:
                self.writer.add(row)
            except ResultsWriteError as exc:
                self.write_error = exc
                return True
        if k % 500 == 0 and self.bar is not None:
            self.bar.n = k
            self.bar.refresh()
        return stop

    def _real_sum(self, row) -> float:
        total = 0.0
        for i in self.real:
            total += row[i + 1]
        return total

    def _connected_check(self, vals, t) -> bool:
        for name, s in self.connected:
            if not math.isfinite(vals[s]):
                self.bad_connection = (name, vals[s], t)
                return True
        return False

    def _flag(self, row, t) -> None:
        for i in self.real:
            value = row[i + 1]
            if not math.isfinite(value) and self.record[i] not in self.non_finite:
                self.non_finite[self.record[i]] = t
