"""A study's parameters checked against its FMUs once, before any point runs.

Every parameter a study names (``[run.parameters]``, each axis's ``parameter``) must be a
causality-parameter variable of its instance's FMU, and an axis with ``relative = true`` needs a
nominal value: ``[run.parameters]``'s, else the base scenario's, else the FMU's start value. A
mistake is one :class:`pptc.errors.ScenarioError` naming the study file, the key and the closest
parameter (case aside: ``lambda`` suggests ``Lambda``), before anything is run or written.
"""

from __future__ import annotations

import math
import os
import sys

from ..config.scenario import load_scenario
from ..config.study import Study
from ..errors import PptcError, ScenarioError
from ..master.modeldesc import load_model_description
from ..master.validation import study_value_problem
from ..names import hint
from ..runner import resolve_fmus

__all__ = ["StudyParameters", "check_parameters", "check_size", "size_problem", "study_bytes", "memory_budget",
           "STUDY_POINT_BYTES", "STUDY_MEMORY", "point_count", "most_steps"]


def _warnings_only(line: str) -> None:
    """The FMU builds' log: silent but for a warning (a binary shipped unpatched), on stderr."""
    if str(line).startswith("warning: "):
        print(line, file=sys.stderr)


class StudyParameters:
    """The base scenario's instances and their FMUs' parameters, read once (missing FMUs are built).

    Parameters
    ----------
    study : Study
    builtin_fmus : iterable of str
        Names accepted as built-in FMUs (:data:`pptc.fmubuild.BUILTIN_NAMES`).
    """

    def __init__(self, study: Study, builtin_fmus=()) -> None:
        self.study = study
        scenario = load_scenario(study.scenario_path, builtin_fmus)
        self.instances = {i.name: i for i in scenario.instances}
        try:
            paths = resolve_fmus(scenario, log=_warnings_only)
        except PptcError as exc:            # a plant description that does not build: the scenario's key
            raise exc.at(file=study.scenario_path) from None
        self.fmus = {name: paths[name] for name in self.instances}
        self._variables: dict = {}

    def variables(self, inst: str) -> dict:
        """Name -> fmpy ModelVariable of instance ``inst``'s FMU."""
        if inst not in self._variables:
            md = load_model_description(self.fmus[inst])
            self._variables[inst] = {v.name: v for v in md.modelVariables}
        return self._variables[inst]

    def check(self, parameter: str, key: str, relative: bool = False) -> None:
        """Raise a ScenarioError at ``key`` of the study unless ``parameter`` is a parameter of its
        instance's FMU (and, when ``relative``, has a nominal value)."""
        inst, _, var = parameter.partition(".")
        if inst not in self.instances:
            raise ScenarioError(f"unknown instance {inst!r} in {parameter!r}"
                                f"{hint(inst, list(self.instances), '; instances: ' + ', '.join(self.instances))}",
                                self.study.source, key)
        variables = self.variables(inst)
        v = variables.get(var)
        if v is None or v.causality != "parameter":
            params = [n for n, x in variables.items() if x.causality == "parameter"]
            what = "no parameter" if v is None else f"no parameter (causality {v.causality}):"
            raise ScenarioError(f"{self.fmus[inst].name} has {what} {var!r}"
                                f"{hint(var, params)} (list them with: pptc inspect "
                                f"{self.instances[inst].fmu} --causality parameter)", self.study.source, key)
        if relative and self.nominal(parameter) is None:
            raise ScenarioError(f"relative = true needs a nominal value of {parameter}, "
                                f"and neither the study, the scenario nor the FMU gives one (set it in "
                                f"[run.parameters])", self.study.source, key)

    def nominal(self, parameter: str):
        """The nominal value of ``parameter`` (``[run.parameters]``, the scenario, the FMU's start
        value; the study's step for ``"step"``), or None when none is given."""
        if parameter == "step":
            return self.study.step
        if parameter in self.study.parameters:
            return self.study.parameters[parameter]
        inst, _, var = parameter.partition(".")
        if var in self.instances[inst].parameters:
            return self.instances[inst].parameters[var]
        v = self.variables(inst).get(var)
        if v is None or v.start is None:
            return None
        try:
            return float(v.start)
        except (TypeError, ValueError):
            return None


def check_parameters(study: Study, builtin_fmus=()) -> StudyParameters:
    """Check every parameter the study names (:meth:`Study.parameter_keys`) against its FMUs.

    Returns
    -------
    StudyParameters
        Whose :meth:`~StudyParameters.nominal` gives the nominal values for the study's points.

    Raises
    ------
    ScenarioError
        At the first parameter at fault, naming the study file and its key; or at the first point's
        step no run can have (:meth:`pptc.config.study.Study.check_steps`), naming its axis.
    """
    check_size(study)
    known = StudyParameters(study, builtin_fmus)
    for parameter, key, relative in study.parameter_keys():
        known.check(parameter, key, relative)
    bad = study_value_problem(study, known.variables, known.nominal)    # each value against its parameter
    if bad is not None:
        raise ScenarioError(bad[1], study.source, bad[0])
    study.check_steps(known.nominal)
    return known


STUDY_POINT_BYTES = 4000
"""Bytes the study's own process keeps per point until its table is written, on either engine: the
point, its description for a worker, its row (measured with ``tracemalloc``: 3.4 kB a point after
10,000 points of Example 2, 4.0 kB at the peak; docs/performance.md)."""

STUDY_MEMORY = 2 * 2 ** 30
"""The memory a study may take (:func:`study_bytes`), or three quarters of the memory available, if less."""


def study_bytes(points: int, per_point: int, workers: int, chunk_bytes: int = 256 * 2 ** 20) -> int:
    """The memory a study of ``points`` points needs at its peak: :data:`STUDY_POINT_BYTES` each in its
    own process, and in each of ``workers`` workers the chunk it holds at a time (at most
    ``chunk_bytes`` of points of ``per_point`` bytes: :data:`pptc.batch.problem.CHUNK_BYTES`,
    :func:`pptc.batch.problem.point_bytes_of`; at least one point).

    Parameters
    ----------
    points : int
        The study's points.
    per_point : int
        What a point keeps in a worker's chunk (0: nothing counted there, the FMU engine).
    workers : int
        The processes that run chunks at once.
    chunk_bytes : int
        What a chunk may keep (:data:`pptc.batch.problem.CHUNK_BYTES`).

    Returns
    -------
    int
        Bytes.
    """
    held = 0 if per_point <= 0 else min(points, max(1, chunk_bytes // per_point)) * per_point
    return points * STUDY_POINT_BYTES + max(1, min(workers, points)) * held


def memory_budget() -> int:
    """:data:`STUDY_MEMORY`, or three quarters of the memory available now (``MemAvailable``), if less."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            available = next(int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvailable:"))
    except (OSError, StopIteration, ValueError, IndexError):
        try:
            available = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError):
            available = STUDY_MEMORY
    return min(STUDY_MEMORY, available * 3 // 4)


def point_count(study: Study) -> int:
    """How many points ``study`` has (its blocks' samples and grids), known before any is drawn."""
    return sum(block.samples if block.kind == "montecarlo" else math.prod(len(a.values) for a in block.axes)
               for block in study.blocks)


def most_steps(study: Study) -> tuple[int, float]:
    """The most steps a point of ``study`` can have, and its step (the smallest positive step given)."""
    steps = [study.step]
    for block in study.blocks:
        for axis in block.axes:
            if "step" in axis.parameters:
                factor = study.step if axis.relative else 1.0
                steps += [v * factor for v in (axis.values or (axis.low,))]   # type: ignore[operator]
    step = min((h for h in steps if isinstance(h, (int, float)) and h > 0), default=study.step)
    return int((study.stop - study.start) / step * (1 + 1e-12) + 1e-9), step


def size_problem(points: int, per_point: int, workers: int, budget: int, chunk_bytes: int = 256 * 2 ** 20) -> str | None:
    """Why a study of ``points`` points is more than ``budget`` bytes can hold (:func:`study_bytes`),
    naming the points and the bytes; or None."""
    need = study_bytes(points, per_point, workers, chunk_bytes)
    if need <= budget:
        return None
    chunk = need - points * STUDY_POINT_BYTES
    return (f"{points} points need {need / 2 ** 20:,.0f} MiB ({STUDY_POINT_BYTES} bytes a point in the study's process"
            + (f", {per_point} bytes a point in the chunks of {workers} workers: {chunk / 2 ** 20:,.0f} MiB" if chunk else "")
            + f"), more than the {budget / 2 ** 20:,.0f} MiB a study may take (docs/performance.md); split the study")


def check_size(study: Study, workers: int | None = None, engine: str | None = None) -> None:
    """Refuse a study whose points need more memory than a study may take
    (:func:`pptc.batch.problem.memory_budget`), before any point is drawn; ``workers``: the local
    cores by default, ``engine``: the study's.

    Raises
    ------
    ScenarioError
        Naming the block whose points go beyond the budget (``montecarlo[0].samples``), the points and the bytes.
    """
    workers = workers or os.cpu_count() or 1
    per_point, chunk_bytes = 0, 0
    if (engine or study.engine) == "batch":         # the batch engine's modules only for its studies
        from ..batch import kernel
        from ..batch.problem import CHUNK_BYTES, point_bytes_of

        steps, step = most_steps(study)
        per_point, chunk_bytes = point_bytes_of(max(1, steps), study.decimation, step, kernel.available()), CHUNK_BYTES
    budget, total = memory_budget(), 0
    for i, block in enumerate(study.blocks):
        total += block.samples if block.kind == "montecarlo" else math.prod(len(a.values) for a in block.axes)
        problem = size_problem(total, per_point, workers, budget, chunk_bytes)
        if problem is not None:
            where = f"{block.kind}[{i}]" + (".samples" if block.kind == "montecarlo" else "")
            raise ScenarioError(problem, str(study.source), where)
