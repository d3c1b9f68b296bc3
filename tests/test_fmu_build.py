"""pptc build: validation, contents, rebuild only on change, no host dependencies."""

import json
import subprocess
import sys
import textwrap
import zipfile

from fmpy import read_model_description
from fmpy.validation import validate_fmu

from pptc.fmubuild import VARIANTS, build_fmu, source_hash
from pptc.cli import main

EXPECTED = ({"PptcPlantExample1", "PptcPlantExample2", "PptcReference"}
            | {f"PptcControllerN{n}" for n in range(2, 9)})


def test_all_fmus_built_and_valid(built_fmus):
    assert set(built_fmus) == EXPECTED
    for name, path in built_fmus.items():
        assert validate_fmu(str(path)) == [], name


def test_model_descriptions(built_fmus):
    for name, path in built_fmus.items():
        md = read_model_description(str(path))
        cs = md.coSimulation
        assert cs.modelIdentifier == name
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.needsExecutionTool
        assert not cs.canInterpolateInputs
        de = md.defaultExperiment
        assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 50.0, 1e-3)
        for v in md.modelVariables:
            assert v.description, (name, v.name)
            if v.type == "Real":
                assert v.unit, (name, v.name)
            if v.causality == "output":   # states a host may set (initial exact), or computed ones
                assert v.initial in ("exact", "calculated"), (name, v.name)
            if v.type in ("Integer", "Boolean") or v.causality == "parameter":
                assert v.variability in ("fixed", "tunable", "discrete"), (name, v.name)


def test_start_values_are_the_spec_defaults(built_fmus):
    md = read_model_description(str(built_fmus["PptcPlantExample1"]))
    s = {v.name: float(v.start) for v in md.modelVariables if v.start is not None and v.type != "String"}
    assert (s["hbar"], s["iota"], s["Lambda"], s["aleph0"]) == (1.0, 3.1635, 0.345, 0.0)
    assert (s["d1"], s["d2"], s["d3"]) == (0.7, 0.04, 0.1)
    for n in range(2, 9):   # every order has the same generic defaults
        md = read_model_description(str(built_fmus[f"PptcControllerN{n}"]))
        s = {v.name: v.start for v in md.modelVariables if v.start is not None}
        assert [float(s[f"k{i}"]) for i in range(1, n + 1)] == [2.0] * n
        assert [float(s[f"r{i}"]) for i in range(1, n + 1)] == [1.0] * n
        assert [float(s[f"sigma{i}"]) for i in range(1, n + 1)] == [0.1] * n
        assert float(s["yr_amplitude"]) == 0.35 and int(s["m"]) == 3
        assert (float(s["w1"]), float(s["w2"]), float(s["w3"]), float(s["iota_c"])) == (0.3, 0.05, 0.1, 3.1635)


def test_value_references_are_stable(built_fmus):
    md = read_model_description(str(built_fmus["PptcControllerN3"]))
    names = [v.name for v in sorted(md.modelVariables, key=lambda v: v.valueReference)]
    assert names[:4] == ["x1", "x2", "x3", "yr_in"]
    assert names[4:12] == ["v", "yr", "e1", "zeta1", "omega", "band_lower", "band_upper", "bound_ratio"]
    md = read_model_description(str(built_fmus["PptcPlantExample2"]))
    names = [v.name for v in sorted(md.modelVariables, key=lambda v: v.valueReference)]
    assert names[:5] == ["v", "x1", "x2", "y", "aleph"]


def test_direct_feedthrough_declared(built_fmus):
    md = read_model_description(str(built_fmus["PptcControllerN3"]))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps["v"] == ["x1", "x2", "x3", "yr_in"]
    md = read_model_description(str(built_fmus["PptcPlantExample1"]))
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps["aleph"] == ["v"] and deps["x1"] == []


def test_each_fmu_ships_only_its_packages(built_fmus):
    for name, path in built_fmus.items():
        with zipfile.ZipFile(path) as z:
            files = z.namelist()
            variant = json.loads(z.read("resources/pptc_variant.json"))
        tops = {f.split("/")[1] for f in files if f.startswith("resources/") and f.count("/") >= 2}
        wanted = "plant" if "Plant" in name else "reference" if "Reference" in name else "controller"
        others = {"plant", "controller", "reference"} - {wanted}
        assert variant["core"].startswith(f"pptcfmu_{wanted}_") and variant["core"] in tops
        assert not any(t.startswith(f"pptcfmu_{other}_") for t in tops for other in others)
        assert not {"plant", "controller", "reference", "fmus", "pptc"} & tops


def test_rebuild_only_when_sources_changed(tmp_path):
    variant = VARIANTS[0]
    path, rebuilt = build_fmu(variant, tmp_path)
    assert rebuilt
    before = path.stat().st_mtime_ns
    path2, rebuilt = build_fmu(variant, tmp_path)
    assert not rebuilt and path2.stat().st_mtime_ns == before
    # an FMU whose recorded hash differs (built from other sources) is rebuilt
    with zipfile.ZipFile(path) as z:
        items = {n: z.read(n) for n in z.namelist()}
    cfg = json.loads(items["resources/pptc_variant.json"])
    cfg["source_hash"] = "0" * 64
    items["resources/pptc_variant.json"] = json.dumps(cfg).encode()
    with zipfile.ZipFile(path, "w") as z:
        for n, data in items.items():
            z.writestr(n, data)
    _, rebuilt = build_fmu(variant, tmp_path)
    assert rebuilt


def test_source_hash_distinguishes_variants():
    hashes = {source_hash(v) for v in VARIANTS}
    assert len(hashes) == len(VARIANTS)


def test_cli_build_and_errors(tmp_path, capsys):
    assert main(["build", "--out", str(tmp_path), "--only", "PptcPlantExample2"]) == 0
    assert (tmp_path / "PptcPlantExample2.fmu").is_file()
    assert "built" in capsys.readouterr().out
    assert main(["build", "--out", str(tmp_path), "--only", "PptcPlant"]) == 2
    err = capsys.readouterr().err
    assert "PptcPlant" in err and "PptcPlantExample1" in err and "Traceback" not in err
    (tmp_path / "file").write_text("x")
    assert main(["build", "--out", str(tmp_path / "file")]) == 2
    capsys.readouterr()
    assert main(["build", "--out", str(tmp_path / "three"), "--fmi", "3", "--only", "PptcPlantExample2"]) == 0
    assert (tmp_path / "three" / "PptcPlantExample2.fmu").is_file()      # more in tests/test_fmi3_build.py


def test_fmus_need_nothing_from_the_project(built_fmus, tmp_path):
    """Run every FMU in a fresh interpreter where plant, controller, fmus and pptc cannot be imported."""
    script = tmp_path / "run.py"
    script.write_text(textwrap.dedent("""
        import sys, importlib.abc
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in {"plant", "controller", "reference", "fmus", "pptc"}:
                    raise ImportError("blocked: " + name)
        sys.meta_path.insert(0, Block())
        from fmpy import simulate_fmu
        for path in sys.argv[1:]:
            res = simulate_fmu(path, stop_time=0.05, step_size=1e-3)
            print(path, len(res))
        import os
        sys.stdout.flush()
        os._exit(0)      # skip pythonfmu's exit-time destructor (see pptc.cli.process)
    """))
    out = subprocess.run([sys.executable, str(script), *map(str, built_fmus.values())], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count(" 51") == len(built_fmus), out.stdout
