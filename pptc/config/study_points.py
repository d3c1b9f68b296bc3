"""A study's points in bulk (:meth:`pptc.config.study.Study.points`): the values of a block's axes
drawn in one call, and the points' ids printed around each point's own fields; the same values and
ids as one draw, and one ``json.dumps``, at a time (``tests/test_batch_points.py``)."""

from __future__ import annotations

import hashlib
import itertools
import json
import math

import numpy as np

from . import tomlfile

__all__ = ["PointIds", "block_values", "check_steps"]


class PointIds:
    """:meth:`Study.point_id` of many points: the fields every point shares printed once, around each
    point's own (``json.dumps(..., sort_keys=True)`` of the same dict, so the same text)."""

    def __init__(self, study) -> None:
        fields = {"scenario": str(study.scenario_path), "stop": study.stop, "order": study.order,
                  "decimation": study.decimation, "step": "@STEP@", "parameters": "@PARAMETERS@"}
        if study.parameters:
            fields["run_parameters"] = {k: repr(v) for k, v in sorted(study.parameters.items())}
        text = json.dumps(fields, sort_keys=True)
        head, rest = text.split('"@PARAMETERS@"')      # "parameters" sorts before "step"
        middle, tail = rest.split('"@STEP@"')
        self.parts = head, middle, tail

        self._keys: dict = {}

    def of(self, params: dict, step) -> str:
        """The id of the point of ``params`` and ``step`` (numbers: their ``repr`` needs no escape in JSON)."""
        head, middle, tail = self.parts
        names = tuple(params)
        keys = self._keys.get(names)
        if keys is None:        # the names of a block's points, sorted and printed once
            keys = self._keys[names] = [(k, json.dumps(k) + ': "') for k in sorted(names)]
        own = "{" + ", ".join(key + repr(params[k]) + '"' for k, key in keys) + "}"
        return hashlib.sha256(f'{head}{own}{middle}"{step!r}"{tail}'.encode()).hexdigest()[:16]


def block_values(block) -> list:
    """The values of a block's axes, one list per axis (a point per position): a sweep's grid product,
    or a Monte Carlo block's draws (one generator from the seed, the axes of a sample drawn one after
    the other, a sample after the other: the draws of a loop over samples and axes, to the bit)."""
    if block.kind == "sweep":
        grids = _product([a.values for a in block.axes])
        return [list(column) for column in zip(*grids)] if grids else [[] for _ in block.axes]
    rng = np.random.default_rng(block.seed)
    log = [a.distribution == "loguniform" for a in block.axes]
    low = np.array([math.log(a.low) if lg else a.low for a, lg in zip(block.axes, log)])
    high = np.array([math.log(a.high) if lg else a.high for a, lg in zip(block.axes, log)])
    draws = rng.uniform(low, high, size=(block.samples, len(block.axes))).T.tolist()
    return [[math.exp(v) for v in column] if lg else column for column, lg in zip(draws, log)]


def _product(grids):
    return list(itertools.product(*grids))


def check_steps(study, nominal) -> None:
    """:meth:`pptc.config.study.Study.check_steps`: every step a ``"step"`` axis gives a point, checked."""
    for block in study.blocks:
        stepped = [i for i, a in enumerate(block.axes) if "step" in a.parameters]
        if not stepped:
            continue
        axis = block.axes[stepped[-1]]          # the last one sets the step (Study.points)
        factor = nominal("step") if axis.relative else 1.0
        for value in dict.fromkeys(block_values(block)[stepped[-1]]):
            tomlfile.check_experiment(str(study.source), study.start, study.stop, value * factor, study.order,
                                      {"start": "experiment.start", "stop": "run.stop", "step": axis.where,
                                       "order": "run.order"})
