"""The batch engine takes scenarios as users write them (issue 32): a plant FMU built with
``pptc build --plant`` and a controller built with ``--controller-for``, named by their ``.fmu`` paths,
run on the batch engine with the FMU files' own defaults, to the FMU engine's bits; an FMU built by
other sources (or no project FMU at all) still goes to the FMU engine, saying why."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

from pptc.config.scenario import load_scenario
from pptc.fmubuild import BUILTIN_NAMES
from pptc.studies.batch_points import batch_reason
from pptc.studies.points import PointSpec

from test_batch_engine import _assert_same, _batch, _exact, _fmu

ROOT = Path(__file__).resolve().parent.parent
PLANT = ROOT / "scenarios" / "plants" / "motor_link.toml"


def _built(tmp_path) -> tuple[Path, Path]:
    out = tmp_path / "fmus"
    done = subprocess.run([sys.executable, "-m", "pptc.cli", "build", "--plant", str(PLANT), "--controller-for",
                           str(PLANT), "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    return out / "MotorLink.fmu", out / "PptcControllerForMotorLink.fmu"


def _scenario(tmp_path, plant: Path, controller: Path) -> Path:
    text = (ROOT / "scenarios" / "motor-link.toml").read_text()
    text = text.replace('fmu = "plants/motor_link.toml"', f'fmu = "{plant}"')
    text = text.replace('fmu = "PptcControllerN3"', f'fmu = "{controller}"')
    text = text.replace(", g1 = 1.0, g2 = 5.0, g3 = 10.0 }", " }")     # the controller's own defaults give them
    path = tmp_path / "files.toml"
    path.write_text(text)
    return path


def test_fmu_files_the_project_built_run_on_the_batch_engine_to_the_fmus_bits(tmp_path):
    plant, controller = _built(tmp_path)
    path = _scenario(tmp_path, plant, controller)
    scenario = load_scenario(path, BUILTIN_NAMES)
    assert batch_reason(scenario) is None
    sets = [{}, {"plant.iota": 2.4}, {"controller.k2": 20.0, "controller.k3": 20.0}]   # the last at the limits
    specs = [PointSpec(f"p{i}", "files", {}, values, 1e-3, 3.0, "gauss-seidel", 10, False, str(path),
                       str(tmp_path / "points" / f"p{i}")) for i, values in enumerate(sets)]
    batch, fmu = _batch(scenario, specs), _fmu(specs)
    assert fmu["p2"]["saturated_fraction"] > 0.01 and fmu["p2"]["max_abs_v"] <= 24.0   # limits_known: a default
    for spec in specs:
        _assert_same(spec, fmu[spec.id], batch[spec.id], exact=_exact())


def test_an_fmu_file_of_other_sources_goes_to_the_fmu_engine(tmp_path):
    plant, controller = _built(tmp_path)
    changed = tmp_path / "Changed.fmu"
    with zipfile.ZipFile(controller) as src, zipfile.ZipFile(changed, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename.endswith("pptc_variant.json"):
                data = data.replace(b'"source_hash": "', b'"source_hash": "0')
            dst.writestr(item, data)
    reason = batch_reason(load_scenario(_scenario(tmp_path, plant, changed), BUILTIN_NAMES))
    assert reason is not None and "is not one of the project's own FMUs" in reason


def test_an_analysis_loop_that_names_no_aleph_runs_on_the_batch_engine_as_on_the_fmus(tmp_path):
    text = (ROOT / "scenarios" / "motor-link.toml").read_text().replace('aleph = "plant.aleph"\n', "")
    text = text.replace('fmu = "plants/motor_link.toml"', f'fmu = "{PLANT}"')
    path = tmp_path / "no-aleph.toml"
    path.write_text(text)
    scenario = load_scenario(path, BUILTIN_NAMES)
    assert batch_reason(scenario) is None
    specs = [PointSpec(f"p{i}", "loop", {}, values, 1e-3, 2.0, "gauss-seidel", 10, False, str(path),
                       str(tmp_path / "points" / f"p{i}"))
             for i, values in enumerate([{}, {"controller.k2": 20.0, "controller.k3": 20.0}])]
    batch, fmu = _batch(scenario, specs), _fmu(specs)
    for spec in specs:
        for metric in ("max_abs_aleph", "max_abs_v_applied", "saturated_fraction"):
            assert fmu[spec.id][metric] is None and batch[spec.id][metric] is None
        _assert_same(spec, fmu[spec.id], batch[spec.id], exact=_exact())
