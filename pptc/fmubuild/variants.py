"""What can be built: the built-in FMUs and the variants made from descriptions and tables.

A :class:`FmuVariant` is one FMU: an adapter of :mod:`pptc.fmus`, the model package it wraps
(:mod:`pptc.plant`, :mod:`pptc.controller` or :mod:`pptc.reference`) and its configuration,
which goes into the FMU's variant file.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import BuildError

__all__ = ["FmuVariant", "adapter_file", "VARIANTS", "BUILTIN_NAMES", "DEFAULT_BUILD", "CONTROLLER_ORDERS",
           "FMI_VERSIONS", "controller_variant", "plant_variant", "builtin_variant", "check_fmi"]


@dataclass(frozen=True)
class FmuVariant:
    """One FMU to build: an adapter, the package it wraps and its configuration."""

    name: str          # modelIdentifier and file stem
    adapter: str       # file in pptc/fmus (the repository's fmus/)
    package: str       # the model package the adapter wraps: "plant", "controller" or "reference"
    config: tuple      # (key, value) pairs written to the variant file

    @property
    def filename(self) -> str:
        return f"{self.name}.fmu"


def adapter_file(package: str) -> str:
    """The adapter of :mod:`pptc.fmus` that wraps the model package ``package``."""
    return f"{package}_fmu.py"


CONTROLLER_ORDERS = range(2, 9)
"""Orders n of the built-in controller FMUs ``PptcControllerN<n>``."""

FMI_VERSIONS = (2, 3)


def check_fmi(fmi) -> int:
    """``fmi`` if it is an FMI version that can be built (2 or 3)."""
    if isinstance(fmi, bool) or fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version must be one of {', '.join(map(str, FMI_VERSIONS))}, got {fmi!r}", key="fmi")
    return fmi


def controller_variant(order: int) -> FmuVariant:
    """The built-in controller FMU of order ``order`` (2..8), with the generic defaults."""
    if isinstance(order, bool) or not isinstance(order, int) or order not in CONTROLLER_ORDERS:
        raise BuildError(f"controller order must be an integer in {CONTROLLER_ORDERS.start}.."
                         f"{CONTROLLER_ORDERS.stop - 1}, got {order!r}", key="order")
    return FmuVariant(f"PptcControllerN{order}", adapter_file("controller"), "controller", (("order", order),))


def plant_variant(description) -> FmuVariant:
    """The plant FMU of a checked :class:`pptc.plant.PlantDescription` (named after it)."""
    return FmuVariant(description.name, adapter_file("plant"), "plant", (("description", description.to_data()),))


def _example_plants() -> tuple[FmuVariant, ...]:
    from ..plant import EXAMPLES, example_description

    return tuple(plant_variant(example_description(name)) for name in EXAMPLES)


VARIANTS: tuple[FmuVariant, ...] = (_example_plants() + tuple(controller_variant(n) for n in CONTROLLER_ORDERS)
                                    + (FmuVariant("PptcReference", adapter_file("reference"), "reference", ()),))
"""The built-in FMUs: the paper's two plants (from ``plant/examples/*.toml``), one controller FMU
per order 2..8, and the reference signals."""

BUILTIN_NAMES = tuple(v.name for v in VARIANTS)
"""The built-in FMUs' names, as a scenario may name them."""

DEFAULT_BUILD = ("PptcPlantExample1", "PptcPlantExample2", "PptcControllerN3", "PptcControllerN2", "PptcReference")
"""What ``pptc build`` builds without ``--only``, ``--all`` or ``--controller-order``: the paper's examples."""


def builtin_variant(name: str) -> FmuVariant:
    """The built-in FMU called ``name``."""
    for variant in VARIANTS:
        if variant.name == name:
            return variant
    from ..names import hint

    raise BuildError(f"unknown FMU {name!r}{hint(name, BUILTIN_NAMES)}; built-in FMUs: {', '.join(BUILTIN_NAMES)}")
