"""The generated code of every target, printed from one form, against golden files.

The controller's law (orders 2..8, the MTN and the RBF approximator) and the plant's RK4 step
(orders 1..8, a plant with input gains, one with gains and actuator limits) are each one form
(:mod:`pptc.plant.codeform`); the FMUs' scalar code, the numpy array path and the compiled kernels
over points are printed from it. A change to a printer or a form shows here as a diff of the
printed text, reviewed and then accepted with ``PPTC_UPDATE_GOLDEN=1 python -m pytest
tests/test_printed_code.py`` (which rewrites ``tests/golden/``).

Each printed text is also compiled, so a golden file is code that runs; the bits the targets give
are compared in tests/test_lawgen.py, tests/test_batch_parts.py and tests/test_batch_engine.py.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pptc.batch.arraycode import array_source
from pptc.batch.kernel import block_module_text
from pptc.controller.lawgen import law_form
from pptc.plant.codeform import scalar_source
from pptc.plant.description import load_description, parse_description

GOLDEN = Path(__file__).parent / "golden"
PLANTS = Path(__file__).resolve().parent.parent / "scenarios" / "plants"


def _chain(order: int):
    """A plant of ``order`` with a parameter, a call of the time alone and a call of a state."""
    f = [f"-{i}.5*x{i} + a*sin(x{i})" for i in range(1, order + 1)]
    return parse_description({"name": f"Chain{order}", "f": f, "tau": ["0.1*sin(t)"] * order,
                              "parameters": {"a": 0.2}})


def _law_texts(n: int, m: int) -> dict:
    form = law_form(n, m)
    return {"scalar": scalar_source(form), "array": array_source(form)}


def _plant_texts(desc) -> dict:
    form = desc.step_form
    return {"scalar": scalar_source(form), "array": array_source(form)}


CASES = {f"law_n{n}_m2": (lambda n=n: _law_texts(n, 2)) for n in range(2, 9)}
CASES["law_n3_m3"] = lambda: _law_texts(3, 3)
CASES["law_rbf_n2"] = lambda: {"array": array_source(law_form(2, 2, (3, 4)))}
CASES["law_rbf_n3"] = lambda: {"array": array_source(law_form(3, 2, (2, 3, 4)))}
CASES.update({f"plant_chain{n}": (lambda n=n: _plant_texts(_chain(n))) for n in range(1, 9)})
CASES["plant_gains3"] = lambda: _plant_texts(load_description(PLANTS / "gains3.toml"))
CASES["plant_arm_limited"] = lambda: _plant_texts(load_description(PLANTS / "arm_limited.toml"))
CASES.update({f"kernel_chain{n}_m2": (lambda n=n: {"kernel": block_module_text(n, 2, _chain(n))}) for n in (2, 4, 8)})
CASES["kernel_gains3_m2"] = lambda: {"kernel": block_module_text(3, 2, load_description(PLANTS / "gains3.toml"))}
CASES["kernel_arm_limited_m3"] = lambda: {"kernel": block_module_text(2, 3, load_description(PLANTS /
                                                                                            "arm_limited.toml"))}
CASES["law_compensated_n3_m2"] = lambda: {"scalar": scalar_source(law_form(3, 2, None, True))}
CASES["kernel_motor_link_compensated_m3"] = lambda: {"kernel": block_module_text(
    3, 3, load_description(PLANTS / "motor_link.toml"), compensated=True)}


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_target_prints_its_golden_text(case):
    texts = CASES[case]()
    for target, text in texts.items():
        compile(text, f"<{case} {target}>", "exec")          # printed code is code
        path = GOLDEN / f"{case}.{target}.py.txt"
        if os.environ.get("PPTC_UPDATE_GOLDEN") == "1":
            path.parent.mkdir(exist_ok=True)
            path.write_text(text)
        assert path.is_file(), f"{path.name} missing: review the text, then PPTC_UPDATE_GOLDEN=1 writes it"
        assert text == path.read_text(), f"{case} {target}: printed text differs from {path.name}"


def test_a_changed_form_changes_every_target():
    """The targets read the form, not each other's text: a different law is different in all of them."""
    a, b = _law_texts(2, 2), _law_texts(3, 2)
    assert all(a[target] != b[target] for target in a)
    plant = _chain(2)
    assert block_module_text(2, 2, plant) != block_module_text(2, 3, plant)


def test_no_golden_file_is_left_over():
    names = {f"{case}.{target}.py.txt" for case, make in CASES.items() for target in make()}
    extra = sorted(p.name for p in GOLDEN.glob("*.py.txt") if p.name not in names)
    assert not extra, f"golden files no case prints: {extra}"
