"""FMUs whose defaults are a scenario's values: the variants an exported archive ships.

A host that applies no parameter values (fmpy's ``simulate_ssp`` ignores an SSD's parameter
bindings; the ``ecos`` program applies them only with ``--parameterSet``) runs each FMU with its
own defaults. A pythonfmu FMU's defaults are the values its Python code starts with, not the
``start`` attributes of its model description, so rewriting the XML would change nothing: the
project's FMU is built again with the values in its variant file (entry ``defaults``), which the
adapter puts over its own defaults when it is instantiated (``fmus/*_fmu.py``). pythonfmu writes
each parameter's ``start`` from its getter when it builds the model description, so the XML and
the code agree by construction (and ``x1``..``xn`` of a plant start at its ``x1_0``..``xn_0``),
except that pythonfmu writes 16 significant digits, too few for some doubles: such a start is
written again with all 17 (:func:`exact_starts`).

Identity: the variant is another FMU, ``<generic name>_<8 hex digits>`` (modelIdentifier, file and
binary name; the digits hash the generic FMU's name and the values), with its own GUID (each
build draws one) and module names of its own (the builder's content hash covers the values): a
host that caches by modelIdentifier or GUID, and pythonfmu's one interpreter per process, keep it
apart from the generic FMU. Two instances with the same FMU and values share one variant. Its
variant file also names the generic FMU (``generic``); a variant given values again keeps the
union of both, named after the generic FMU.

Only an FMU this project built can be built again (it ships the variant file,
:func:`pptc.fmubuild.identity.read_variant`), and from this installation's sources: an FMU whose
recorded source hash differs (built by another version of the project) is refused, rather than
replaced by other code under its name.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from xml.etree import ElementTree as ET

from ..errors import BuildError, InputError
from .builder import build_fmu, source_hash
from .identity import PACKAGES, read_variant
from .unload_hook import rewrite_members
from .variants import FmuVariant, adapter_file

__all__ = ["built_variant", "with_defaults", "build_with_defaults", "exact_starts"]

_BUILDER_KEYS = frozenset({"fmu", "core", "adapter", "fmucore", "layer", "source_hash", "fmi", "tool", "tool_hash"})
"""Entries of a variant file that the builder writes itself; the others are the variant's config."""


def built_variant(path) -> tuple[FmuVariant, int] | None:
    """``(variant, FMI version)`` the FMU file ``path`` was built from, or None for an FMU the
    project did not build. The config keeps the recorded order, so :func:`source_hash` of the
    variant equals the recorded hash when the sources are the same."""
    recorded = read_variant(path)
    if recorded is None or not isinstance(recorded.get("fmu"), str) or not isinstance(recorded.get("core"), str):
        return None
    package = recorded["core"].split("_")[1] if recorded["core"].count("_") >= 2 else None
    if package not in PACKAGES:
        return None
    config = tuple((key, value) for key, value in recorded.items() if key not in _BUILDER_KEYS)
    return FmuVariant(recorded["fmu"], adapter_file(package), package, config), int(recorded.get("fmi", 2))


def with_defaults(variant: FmuVariant, defaults: dict, fmi: int = 2) -> FmuVariant:
    """``variant`` with ``defaults`` (``{parameter: value}``, typed as the FMU's variables) as its
    own defaults: a variant named ``<generic name>_<8 hex digits>`` (the digits also tell an FMI
    3.0 build from an FMI 2.0 one, which one archive may hold side by side)."""
    config = dict(variant.config)
    generic = config.pop("generic", variant.name)
    merged = {**config.pop("defaults", {}), **defaults}
    tag = hashlib.sha256(json.dumps([generic, merged, fmi], sort_keys=True).encode()).hexdigest()[:8]
    return FmuVariant(f"{generic}_{tag}", variant.adapter, variant.package,
                      tuple(config.items()) + (("generic", generic), ("defaults", merged)))


def build_with_defaults(path, defaults: dict, out_dir, log=print) -> Path:
    """Build the variant of the project's FMU ``path`` whose defaults are ``defaults`` into
    ``out_dir`` (the same FMI version); returns its path.

    Raises
    ------
    pptc.errors.BuildError
        ``path`` is not the project's FMU or was built from other sources (key ``fmu``), or its
        model refuses the values when it is made (a plant's hysteresis parameters, say; key
        ``parameters``): one line.
    """
    found = built_variant(path)
    if found is None:
        raise BuildError("was not built by pptc (it ships no resources/pptc_variant.json)", path, "fmu")
    variant, fmi = found
    if source_hash(variant, fmi) != read_variant(path)["source_hash"]:     # type: ignore[index]
        raise BuildError("was built from other sources than this pptc's; build it again (pptc build) to give it "
                         "other defaults", path, "fmu")
    try:
        target, _ = build_fmu(with_defaults(variant, defaults, fmi), Path(out_dir), fmi=fmi, log=log)
    except InputError:                 # the FMU folder or the disk (OutputError), said as it is
        raise
    except ValueError as exc:          # the plant is made at instantiation, from its defaults
        raise BuildError(f"refuses these values as its defaults: {exc}", path, "parameters") from None
    states = {name[:-2]: value for name, value in defaults.items() if variant.package == "plant"
              and _INITIAL_STATE.fullmatch(name)}
    exact_starts(target, {**defaults, **states})
    return target


_INITIAL_STATE = re.compile(r"x[1-9][0-9]*_0")
"""A plant's initial state parameter ``x<i>_0``, the start of its output ``x<i>``."""


def exact_starts(fmu: Path, values: dict) -> bool:
    """Write the ``start`` of each Real (FMI 3.0: Float64) variable named in ``values`` again, as
    ``repr`` of its value, where pythonfmu's 16 digits do not give that value back; the FMU is
    rewritten only then. Returns whether it was."""

    def exact(name: str, data: bytes) -> bytes:
        if name != "modelDescription.xml":
            return data
        root, changed = ET.fromstring(data), False
        for node in root.iter():
            value = values.get(node.get("name"))
            holder = node if node.tag == "Float64" else node.find("Real")
            if isinstance(value, float) and holder is not None and holder.get("start") is not None \
                    and float(holder.get("start")) != value:     # type: ignore[arg-type]
                holder.set("start", repr(value))
                changed = True
        return ET.tostring(root, encoding="utf-8", xml_declaration=True) if changed else data
    return rewrite_members(fmu, exact)
