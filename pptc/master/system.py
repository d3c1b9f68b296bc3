"""A co-simulation system as data: FMU instances, connections, experiment."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["InstanceSpec", "Connection", "Experiment", "System", "ORDERS", "split_name"]

ORDERS = ("gauss-seidel", "jacobi")
"""Master algorithms: see :mod:`pptc.master.schedule`."""


def split_name(qualified: str) -> tuple[str, str]:
    """``"instance.variable"`` -> ``("instance", "variable")``; the variable may contain dots."""
    inst, sep, var = qualified.partition(".")
    if not sep or not inst or not var:
        raise ValueError(f"{qualified!r} is not of the form instance.variable")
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


@dataclass(frozen=True)
class Connection:
    """Output ``source`` ("inst.var") feeds input ``target`` ("inst.var")."""

    source: str
    target: str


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
                raise ValueError(f"experiment {name} must be a finite number, got {value!r}")
        if not self.step > 0:
            raise ValueError(f"experiment step must be > 0, got {self.step}")
        if not self.stop > self.start:
            raise ValueError(f"experiment stop ({self.stop}) must be greater than start ({self.start})")
        if self.step > self.stop - self.start:
            raise ValueError(f"experiment step ({self.step}) is longer than the horizon {self.stop - self.start}")


@dataclass(frozen=True)
class System:
    """Instances (in declaration order), connections, and the variables to record."""

    instances: tuple[InstanceSpec, ...]
    connections: tuple[Connection, ...] = ()
    record: tuple[str, ...] = ()
