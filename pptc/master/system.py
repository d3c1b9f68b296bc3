"""A co-simulation system as data: FMU instances, connections, experiment."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ConfigurationError

__all__ = ["InstanceSpec", "Connection", "Experiment", "System", "ORDERS", "split_name", "experiment_problem"]

ORDERS = ("gauss-seidel", "jacobi")
"""Master algorithms: see :mod:`pptc.master.schedule`."""


def split_name(qualified: str) -> tuple[str, str]:
    """``"instance.variable"`` -> ``("instance", "variable")``; the variable may contain dots."""
    inst, sep, var = qualified.partition(".")
    if not sep or not inst or not var:
        raise ConfigurationError(f"{qualified!r} is not of the form instance.variable")
    return inst, var


@dataclass(frozen=True)
class InstanceSpec:
    """One FMU instance: its FMU file and the values to set before initialization.

    ``parameters`` must name variables of causality parameter; ``start`` may name
    inputs or other variables with a start value.
    """

    name: str
    fmu: Path
    parameters: dict = field(default_factory=dict)
    start: dict = field(default_factory=dict)
    no_feedthrough: tuple | bool = ()
    """Outputs stated to have no direct feedthrough from the inputs (True: all), overriding the FMU's
    ``ModelStructure`` where it declares none."""


@dataclass(frozen=True)
class Connection:
    """Output ``source`` ("inst.var") feeds input ``target`` ("inst.var")."""

    source: str
    target: str


def experiment_problem(start: float, stop: float, step: float) -> tuple[str, str] | None:
    """The first broken rule of a fixed-step experiment as ``(field, problem)``, or None."""
    if not step > 0:
        return "step", f"must be > 0, got {step}"
    if not stop > start:
        return "stop", f"must be greater than experiment.start = {start}, got {stop}"
    if step > stop - start:
        return "step", f"{step} is longer than the horizon stop - start = {stop - start}"
    return None


@dataclass(frozen=True)
class Experiment:
    """Fixed-step experiment: communication points t_k = start + k * step, k = 0 .. steps."""

    start: float
    stop: float
    step: float

    @property
    def steps(self) -> int:
        """Number of steps: floor((stop - start) / step), with 1e-9 slack against rounding."""
        return int((self.stop - self.start) / self.step * (1 + 1e-12) + 1e-9)

    def validate(self) -> None:
        for name in ("start", "stop", "step"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value \
                    or value in (float("inf"), float("-inf")):
                raise ConfigurationError(f"must be a finite number, got {value!r}", key=f"experiment.{name}")
        problem = experiment_problem(self.start, self.stop, self.step)
        if problem is not None:
            raise ConfigurationError(problem[1], key=f"experiment.{problem[0]}")


@dataclass(frozen=True)
class System:
    """Instances (in declaration order), connections, and the variables to record."""

    instances: tuple[InstanceSpec, ...]
    connections: tuple[Connection, ...] = ()
    record: tuple[str, ...] = ()
