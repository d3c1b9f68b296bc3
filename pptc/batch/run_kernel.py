"""A chunk of points run by the compiled kernel (:mod:`pptc.batch.block_source`): arrays in, ends out.

:func:`run_whole` lays a :class:`~pptc.batch.problem.BatchProblem` out as the kernel's arrays (one row
per point: its law constants, plant parameters, gain signs, start, hysteresis, limits and the exact
update's E_i and F_i, computed with ``math`` as the scalar controller computes them), computes what
depends on the time alone once (in the first block), runs the points in blocks of
:data:`~pptc.batch.block_source.POINTS` (each block's whole run one call of ``block``), and turns what
the kernel left (end step and code, the five running sums, the recorded v, the states at the end)
into :class:`~pptc.batch.ends.PointEnd` values with the metrics of
:class:`pptc.batch.metrics.BatchMetrics` (the dominant frequency from the recorded v, in numpy).

Points with a ``linked`` label end together. Blocks are cut between labels, so a label's points
run in one block, in lockstep, and stop at the step one of them fails, as in :mod:`pptc.batch.loop`;
a label of more points than a block holds is run again, up to its earliest failure, where it ran
past it.
"""

from __future__ import annotations

import math

import numpy as np

from ..controller.lawgen import law_constants, law_form
from ..plant import parse_description
from ..plant.integrate import substeps_for
from . import kernel
from .block_source import POINTS, WIDTH
from .ends import PointEnd, end_message
from .kernel_names import CODES, LIMIT_COLUMNS, law_time_lets, time_calls
from .problem import rbf_grids
from .metrics import dominant_frequencies, window_points

__all__ = ["run_whole", "recorded_rows"]

MET_COLUMNS = ("max_ratio", "e2_sum", "max_v", "max_aleph", "tv", "max_va", "nsat")
"""The running sums the kernel leaves per point, in ``MET``'s column order."""


def _rows(columns: dict, names, size: int) -> np.ndarray:
    """A (points, names) array: one row per point, a value given once broadcast to every point."""
    if not names:
        return np.zeros((size, 0))
    return np.ascontiguousarray(np.array([np.broadcast_to(np.asarray(columns[k], dtype=float), (size,))
                                          for k in names], dtype=float).reshape(len(names), size).T)


def _column(value, size: int) -> np.ndarray:
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (size,)))


def _exact_steps(rates: np.ndarray, h: float) -> np.ndarray:
    """Per point ``[exp(-k h) ..., (1 - exp(-k h))/k ...]`` of the rates ``k`` (one row each), as the
    scalar controller computes them (:mod:`pptc.controller.actuator`)."""
    rows = rates.tolist()
    return np.array([[math.exp(-k * h) for k in row] + [-math.expm1(-k * h) / k for k in row] for row in rows],
                    dtype=float).reshape(len(rows), 2 * rates.shape[1])


def recorded_rows(steps: int, decimation: int) -> int:
    """How many values of v a point records (k a multiple of the decimation, and the last point)."""
    return steps // decimation + 2


class _Inputs:
    """The kernel's input arrays of a problem (module docstring)."""

    def __init__(self, p, desc) -> None:
        size, n, s = p.size, p.order, p.plant_settings
        table = law_constants(n, p.compensated)
        self.C = _rows(p.controller_columns, [column for _, column, _ in table], size)
        T = self.C[:, [i for i, (_, _, group) in enumerate(table) if group == "time"]]
        self.SAME = np.all(T == T[:1], axis=1)
        self.PP = _rows(s, list(desc.parameters), size)
        if desc.has_gains and (p.gain_signs is None or len(p.gain_signs) != n):
            raise ValueError(f"plant {desc.name} has input gains: a batch needs their {n} signs")
        self.S = np.ascontiguousarray(np.asarray(p.gain_signs, dtype=float).reshape(n, size).T) \
            if desc.has_gains else np.zeros((size, 0))
        self.X0 = _rows(s, [f"x{i}_0" for i in range(1, n + 1)], size)
        self.V0, self.A0 = _column(s["v0"], size), _column(s["aleph0"], size)
        self.HYS = _rows(s, ["iota", "Lambda", "hbar"], size)
        self.LIM = _rows({k: s.get(k, 0.0) for k in LIMIT_COLUMNS}, list(LIMIT_COLUMNS), size)
        sigma = _rows(p.controller_columns, [f"sigma{i}" for i in range(1, n + 1)], size).tolist()
        h = p.step
        self.EF = np.array([[math.exp(-x * h) for x in row] + [-math.expm1(-x * h) / x for x in row]
                            for row in sigma], dtype=float).reshape(size, 2 * n)
        self.EX = _exact_steps(_rows(p.controller_columns, [f"k{i}" for i in range(2, n + 1)], size), h) \
            if p.compensated else np.zeros((size, 0))
        max_substep = set(np.asarray(s["max_substep"], dtype=float).ravel().tolist())     # not np.unique: its
        if len(max_substep) != 1:                                       # import of numpy.ma costs a worker 30 ms
            raise ValueError("parameter max_substep must be the same for every point of a batch")
        self.substeps = substeps_for(h, max_substep.pop())

    def take(self, rows: np.ndarray) -> "_Inputs":
        """The inputs of the points at ``rows`` only."""
        other = object.__new__(_Inputs)
        for name, value in vars(self).items():
            setattr(other, name, np.ascontiguousarray(value[rows]) if isinstance(value, np.ndarray) else value)
        return other


class _Outputs:
    """What the kernel leaves per point."""

    def __init__(self, size: int, rows: int, n: int) -> None:
        self.KEND, self.CODE, self.ROWS = (np.zeros(size, dtype=np.int64) for _ in range(3))
        self.MET = np.zeros((size, len(MET_COLUMNS)))
        self.REC = np.zeros((size, rows))
        self.XEND = np.zeros((size, n))

    def put(self, rows: np.ndarray, other: "_Outputs") -> None:
        for name, value in vars(other).items():
            getattr(self, name)[rows] = value


def _time_arrays(p, desc, inputs: _Inputs):
    """``SH`` and ``TT``, for the law's values of the time alone at every clock and the plant's calls of
    the time (the chunk's first block fills them)."""
    SH = np.zeros((p.steps + 1, max(1, len(law_time_lets(law_form(p.order, p.m, None, p.compensated, p.cross,
                                                                    rbf_grids(p)))))))
    TT = np.zeros((max(1, p.steps), inputs.substeps, max(1, len(time_calls(desc.step_form)))))
    return SH, TT


def _labels(p) -> tuple[np.ndarray, int]:
    """Each point's label as 0.., or -1 for none; the number of labels."""
    if p.linked is None:
        return np.full(p.size, -1, dtype=np.int64), 0
    _, codes = np.unique(np.asarray(p.linked), return_inverse=True)
    codes = codes.astype(np.int64).reshape(p.size)
    return codes, int(codes.max()) + 1


def _blocks(size: int, label: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of the blocks: at most POINTS points, cut between two labels where one can."""
    out, start = [], 0
    while start < size:
        stop = min(start + POINTS, size)
        if stop < size and label[stop] >= 0 and label[stop - 1] == label[stop]:
            first = stop
            while first > start and label[first - 1] == label[stop]:
                first -= 1
            stop = first if first > start else stop
        out.append((start, stop))
        start = stop
    return out


def _start(module, inputs: _Inputs, a: int, b: int, W: np.ndarray, PT: np.ndarray, limit, label) -> None:
    """Lanes 0..b-a of ``W`` set to the points a..b: their constants, states and sums at the start."""
    columns = {"LIMIT": limit, "LABEL": label}
    for offset, array, column in module.STARTS:
        lanes = W[offset:offset + b - a]
        if array is None:
            lanes[:] = 0.0
        else:
            values = columns[array] if array in columns else getattr(inputs, array)
            lanes[:] = values[a:b] if column is None else values[a:b, column]
    PT[:b - a] = np.arange(b - a)


def _run_blocks(module, p, inputs: _Inputs, SH, TT, limit, label, fresh: bool = True) -> _Outputs:
    """Every point of ``inputs`` to its end (or its ``limit``), block after block (the first one fills
    ``SH`` and ``TT`` when ``fresh``)."""
    size = inputs.C.shape[0]
    out = _Outputs(size, recorded_rows(p.steps, p.decimation), p.order)
    window = window_points(p.step, p.steps)
    use_yr = p.yr_series is not None
    YR = np.asarray(p.yr_series, dtype=float) if use_yr else np.zeros(1)
    W = np.zeros(module.W_ROWS * WIDTH)
    PT = np.zeros(WIDTH, dtype=np.int64)
    RING = np.zeros((window if p.steps + 1 > window else 1) * WIDTH)
    C0 = np.ascontiguousarray(inputs.C[0])
    for a, b in _blocks(size, label):
        cut = slice(a, b)
        _start(module, inputs, a, b, W, PT, limit, label)
        module.block(b - a, float(p.start), float(p.step), int(p.steps), int(p.decimation), int(window),
                     int(inputs.substeps), use_yr, YR, bool(inputs.SAME[cut].all()), SH, TT, C0, out.KEND[cut],
                     out.CODE[cut], out.MET[cut], out.ROWS[cut], out.REC[cut], out.XEND[cut], RING, W, PT,
                     fresh and a == 0)
    return out


def _relink(module, p, inputs: _Inputs, SH, TT, out: _Outputs, label: np.ndarray, labels: int) -> None:
    """Run again, up to its label's earliest failure, every point of a failed label that did not end
    there (its label did not fit in one block)."""
    first = np.full(labels, p.steps + 1, dtype=np.int64)
    failed = (label >= 0) & (out.CODE >= 1) & (out.CODE <= 3)
    np.minimum.at(first, label[failed], out.KEND[failed])
    stop = np.where(label >= 0, first[np.maximum(label, 0)], p.steps + 1)
    again = np.flatnonzero((stop <= p.steps) & (out.KEND != stop))
    if again.size:
        rerun = _run_blocks(module, p, inputs.take(again), SH, TT, stop[again].astype(np.int64),
                            np.full(again.size, -1, dtype=np.int64), fresh=False)
        out.put(again, rerun)


def run_whole(problem) -> dict:
    """Run every point of ``problem`` to its end on the compiled kernel; point position -> its
    :class:`~pptc.batch.ends.PointEnd`."""
    p = problem
    if p.size == 0:
        return {}
    desc = parse_description(p.description, p.description_name)
    inputs = _Inputs(p, desc)
    label, labels = _labels(p)
    module = kernel.block_kernels(p.order, p.m, desc, p.compensated, p.cross, rbf_grids(p))
    SH, TT = _time_arrays(p, desc, inputs)
    out = _run_blocks(module, p, inputs, SH, TT, np.full(p.size, p.steps + 1, dtype=np.int64), label)
    if labels:
        _relink(module, p, inputs, SH, TT, out, label, labels)
    window = window_points(p.step, p.steps)
    freqs = _frequencies(p, out)
    ends, x = {}, out.XEND.T
    for position, (k, code, sums) in enumerate(zip(out.KEND.tolist(), out.CODE.tolist(), out.MET.tolist())):
        status, kind = CODES[code]
        t = p.start + k * p.step
        message = "" if kind is None else end_message(kind, t, position, x)
        ends[position] = PointEnd(status=status, message=message, t_end=t, steps=k,
                                  metrics=_metrics(sums, k, t - p.start, window, freqs[position],
                                                   bool(desc.limits)))
    return ends


def _frequencies(p, out: _Outputs) -> list:
    """The dominant frequency of every point's recorded v, the points of one count of rows together."""
    freqs = [None] * p.size
    for rows in sorted(set(out.ROWS.tolist())):
        where = np.flatnonzero(out.ROWS == rows)
        for position, f in zip(where.tolist(), dominant_frequencies(out.REC[where, :rows], p.step * p.decimation,
                                                                     p.min_frequency_hz)):
            freqs[position] = f
    return freqs


def _metrics(sums, k: int, duration: float, window: int, freq, limited: bool) -> dict:
    """The metrics of :meth:`pptc.batch.metrics.BatchMetrics.finish` from the kernel's sums (``limited``: the
    plant has actuator limits)."""
    max_ratio, e2_sum, max_v, max_aleph, tv, max_va, nsat = sums
    return {"max_bound_ratio": max_ratio, "rms_e1_last_10s": math.sqrt(e2_sum / min(k + 1, window)),
            "max_abs_v": max_v, "max_abs_aleph": max_aleph,
            "v_total_variation_per_s": tv / duration if duration > 0 else None, "v_dominant_frequency_hz": freq,
            "max_abs_v_applied": max_va if limited else None, "saturated_fraction": nsat / (k + 1) if limited else None}
