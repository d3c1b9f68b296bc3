"""The FMUs an archive ships carry the scenario's values as their own defaults.

What a host that applies no parameter value gets from such an FMU (its code's defaults, read
through fmpy without setting anything) is what its modelDescription.xml says (``start``) and what
the scenario says; the variant is a valid FMU of its own (name, GUID, modules), runs as the
generic FMU with the values set, keeps its state, and leaves the generic FMUs alone. The hosts
themselves (fmpy's ``simulate_ssp``, libcosim, Ecos, the container) are run in
``tests/test_dropin.py``.
"""

import hashlib
import json
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmu_harness import Instance, closed_loop
from pptc.cli import main

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
TRICKY = 0.1 + 0.2 - 0.27   # 0.030000000000000027: 17 significant digits, more than pythonfmu writes
SQUARE_SET = {"controller.m": 2, "controller.k1": 2.0 + 2 ** -51, "plant.x1_0": TRICKY, "plant.iota": 2.5,
              "reference.signal": 2, "reference.wn": 3.0}
"""Example 2-square with an Integer, a Boolean (yr_from_input, in the file), Reals that need all 17 digits,
an initial state and the reference FMU's Integer signal."""


def _export(tmp_path, scenario, name, *options):
    target = tmp_path / f"{name}.ssp"
    assert main(["export-ssp", str(scenario), "-o", str(target), *options]) == 0
    return target


def _inner_fmus(ssp, folder) -> dict:
    """{component: FMU file} of an SSP archive, extracted into ``folder``."""
    from xml.etree import ElementTree as ET

    folder.mkdir(exist_ok=True)
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        out = {}
        for comp in root.iter("{http://ssp-standard.org/SSP1/SystemStructureDescription}Component"):
            path = folder / Path(comp.get("source")).name
            path.write_bytes(z.read(comp.get("source")))
            out[comp.get("name")] = path
    return out


def _variant_file(fmu) -> dict:
    with zipfile.ZipFile(fmu) as z:
        return json.loads(z.read("resources/pptc_variant.json"))


def _code_defaults(fmu) -> dict:
    """{name: value} of every variable with a start attribute, as the instantiated FMU returns it
    with nothing set (what a host that applies nothing runs with)."""
    with Instance(fmu, "defaults", initialize=False) as inst:
        get = {"Real": inst.fmu.getReal, "Integer": inst.fmu.getInteger, "Boolean": inst.fmu.getBoolean,
               "String": lambda vrs: [s.decode("utf-8") for s in inst.fmu.getString(vrs)]}
        return {v.name: get[v.type]([v.valueReference])[0] for v in inst.md.modelVariables if v.start is not None}


def _xml_starts(fmu) -> dict:
    convert = {"Real": float, "Integer": int, "Boolean": lambda s: s == "true", "String": str}
    return {v.name: convert[v.type](v.start) for v in read_model_description(str(fmu)).modelVariables
            if v.start is not None}


@pytest.fixture(scope="module")
def square(tmp_path_factory, built_fmus):
    """The default archive of example2-square with :data:`SQUARE_SET`: {component: variant FMU}."""
    tmp = tmp_path_factory.mktemp("square")
    sets = [a for k, v in SQUARE_SET.items() for a in ("--set", f"{k}={v!r}")]
    return _inner_fmus(_export(tmp, SCENARIOS / "example2-square.toml", "square", *sets), tmp / "fmus")


def _scenario_values(component) -> dict:
    import tomllib

    data = tomllib.loads((SCENARIOS / "example2-square.toml").read_text())
    values = dict(data["instances"][component]["parameters"])
    values.update({k.split(".")[1]: v for k, v in SQUARE_SET.items() if k.startswith(component + ".")})
    return values


@pytest.mark.parametrize("component", ["plant", "controller", "reference"])
def test_code_defaults_xml_starts_and_scenario_agree(square, built_fmus, component):
    """Every start in the variant's XML is what its code starts with, bit for bit; the scenario's
    parameters (Real, Integer, Boolean, 17-digit Reals) are both; everything else is the generic FMU's."""
    fmu = square[component]
    code, xml = _code_defaults(fmu), _xml_starts(fmu)
    assert code == xml
    values = _scenario_values(component)
    for name, value in values.items():
        assert xml[name] == code[name] == value and type(xml[name]) is type(value), name
    generic = _xml_starts(built_fmus[_variant_file(fmu)["generic"]])
    assert set(generic) == set(xml)
    differ = {name for name in xml if xml[name] != generic[name]}
    states = {"x1"} if component == "plant" else set()        # x1 starts at x1_0
    assert differ == {n for n in values if values[n] != generic[n]} | states
    assert {n: type(v) for n, v in code.items()} == {n: type(v) for n, v in _code_defaults(
        built_fmus[_variant_file(fmu)["generic"]]).items()}


@pytest.mark.parametrize("component", ["plant", "controller", "reference"])
def test_the_variant_is_an_fmu_of_its_own(square, built_fmus, component):
    fmu = square[component]
    variant = _variant_file(fmu)
    generic_fmu = built_fmus[variant["generic"]]
    assert validate_fmu(str(fmu)) == []
    md, generic_md = read_model_description(str(fmu)), read_model_description(str(generic_fmu))
    assert md.coSimulation.modelIdentifier == fmu.stem == variant["fmu"]
    assert md.coSimulation.modelIdentifier.startswith(variant["generic"] + "_")
    assert md.guid != generic_md.guid
    assert "generic defaults" not in (md.description or "")
    with zipfile.ZipFile(fmu) as z:
        assert f"binaries/linux64/{fmu.stem}.so" in z.namelist()
    generic_variant = _variant_file(generic_fmu)
    for role in ("core", "adapter", "fmucore", "layer"):           # no module shared with the generic FMU
        assert variant[role] != generic_variant[role]
    assert variant["defaults"] == _scenario_values(component)


def test_the_variants_run_as_the_generic_fmus_with_the_values_set(built_fmus, tmp_path):
    """Example 1's variants, nothing set, beside the generic FMUs with the values set, in one process:
    the same rows to the bit; two instances of each variant too; and the FMU state round-trips."""
    import tomllib

    fmus = _inner_fmus(_export(tmp_path, SCENARIOS / "example1.toml", "e1"), tmp_path / "fmus")
    data = tomllib.loads((SCENARIOS / "example1.toml").read_text())
    pstart, cstart = (data["instances"][i]["parameters"] for i in ("plant", "controller"))
    with Instance(built_fmus["PptcPlantExample1"], "gp", pstart) as gp, \
            Instance(built_fmus["PptcControllerN3"], "gc", cstart) as gc, \
            Instance(fmus["plant"], "p1") as p1, Instance(fmus["controller"], "c1") as c1, \
            Instance(fmus["plant"], "p2") as p2, Instance(fmus["controller"], "c2") as c2:
        generic = closed_loop(gp, gc, 3, 1e-3, 300)
        assert closed_loop(p1, c1, 3, 1e-3, 300) == generic
        states = p1.fmu.serializeFMUstate(p1.fmu.getFMUstate()), c1.fmu.serializeFMUstate(c1.fmu.getFMUstate())
        after = closed_loop(p1, c1, 3, 1e-3, 200, k0=300)
        assert closed_loop(p2, c2, 3, 1e-3, 300) == generic
        p2.fmu.setFMUstate(p2.fmu.deSerializeFMUstate(states[0]))
        c2.fmu.setFMUstate(c2.fmu.deSerializeFMUstate(states[1]))
        assert closed_loop(p2, c2, 3, 1e-3, 200, k0=300) == after
        assert closed_loop(gp, gc, 3, 1e-3, 200, k0=300) == after


def _digests(folder: Path) -> dict:
    return {p.relative_to(folder): hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.rglob("*") if p.is_file()}


def test_exporting_leaves_the_generic_fmus_alone(built_fmus, tmp_path):
    folder = next(iter(built_fmus.values())).parent
    before = _digests(folder)
    _export(tmp_path, SCENARIOS / "example1.toml", "a")
    target = tmp_path / "loop.fmu"
    assert main(["export-container", str(SCENARIOS / "example1.toml"), "-o", str(target)]) == 0
    assert _digests(folder) == before


def test_generic_defaults_ship_the_fmus_as_built(built_fmus, tmp_path):
    fmus = _inner_fmus(_export(tmp_path, SCENARIOS / "example1.toml", "g", "--defaults", "generic"), tmp_path / "f")
    assert {c: p.read_bytes() for c, p in fmus.items()} == {
        "plant": built_fmus["PptcPlantExample1"].read_bytes(),
        "controller": built_fmus["PptcControllerN3"].read_bytes()}


def test_same_values_share_one_variant_other_values_get_another(built_fmus, tmp_path):
    import tomllib

    from toml_writer import dumps

    data = tomllib.loads((SCENARIOS / "example1.toml").read_text())
    for name in ("plant2", "plant3"):
        data["instances"][name] = {"fmu": "PptcPlantExample1",
                                   "parameters": dict(data["instances"]["plant"]["parameters"])}
    data["instances"]["plant3"]["parameters"]["iota"] = 2.5
    path = tmp_path / "three.toml"
    path.write_text(dumps(data))
    fmus = _inner_fmus(_export(tmp_path, path, "three"), tmp_path / "f")
    assert fmus["plant"] == fmus["plant2"] != fmus["plant3"]
    assert _xml_starts(fmus["plant3"])["iota"] == 2.5 and _xml_starts(fmus["plant"])["iota"] == 3.1635


def test_fmi3_variants(built_fmus, tmp_path):
    text = (SCENARIOS / "example1.toml").read_text().replace('start = 0.0\n', 'start = 0.0\nfmi = 3\n', 1)
    path = tmp_path / "fmi3.toml"
    path.write_text(text)
    fmus = _inner_fmus(_export(tmp_path, path, "f3", "--set", f"controller.k1={TRICKY!r}", "--set", "controller.m=2"),
                       tmp_path / "f")
    for component, fmu in fmus.items():
        md = read_model_description(str(fmu))
        assert md.fmiVersion == "3.0" and validate_fmu(str(fmu)) == [], component
    starts = {v.name: v.start for v in read_model_description(str(fmus["controller"])).modelVariables}
    assert float(starts["k1"]) == TRICKY and starts["m"] == "2"


def test_values_the_plant_refuses_are_one_line(built_fmus, tmp_path, capsys):
    target = tmp_path / "bad.ssp"
    code = main(["export-ssp", str(SCENARIOS / "example1.toml"), "-o", str(target), "--set", "plant.iota=0.2"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not target.exists()
    assert len(err.splitlines()) == 1 and "instances.plant.parameters" in err and "iota" in err
    assert "Traceback" not in err


def test_an_fmu_built_from_other_sources_is_refused(built_fmus, tmp_path, capsys):
    stale = tmp_path / "Stale.fmu"
    with zipfile.ZipFile(built_fmus["PptcPlantExample1"]) as src, zipfile.ZipFile(stale, "w") as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "resources/pptc_variant.json":
                variant = json.loads(data)
                variant["source_hash"] = "0" * 64
                data = json.dumps(variant).encode()
            dst.writestr(info, data)
    path = tmp_path / "stale.toml"
    path.write_text((SCENARIOS / "example1.toml").read_text().replace('"PptcPlantExample1"', f'"{stale}"'))
    assert main(["export-ssp", str(path), "-o", str(tmp_path / "s.ssp")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "instances.plant.fmu" in err and "other sources" in err
    assert main(["export-ssp", str(path), "-o", str(tmp_path / "s.ssp"), "--defaults", "generic"]) == 0


def test_an_fmu_pptc_did_not_build_ships_as_it_is_with_a_warning(third_party_fmus, tmp_path, capsys):
    """String and Enumeration values (the project's FMUs have none) go only where they can: the SSD's
    parameter set of an FMU that cannot be rebuilt."""
    path = tmp_path / "types.toml"
    path.write_text(f'name = "types"\n[experiment]\nstop = 0.5\nstep = 0.1\n[instances.t]\n'
                    f'fmu = "{third_party_fmus["types"]}"\nparameters = {{ label = "x", mode_par = "fast" }}\n')
    target = tmp_path / "types.ssp"
    assert main(["export-ssp", str(path), "-o", str(target)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "instances.t" in err[0] and "not built by pptc" in err[0]
    fmus = _inner_fmus(target, tmp_path / "f")
    assert fmus["t"].read_bytes() == third_party_fmus["types"].read_bytes()
