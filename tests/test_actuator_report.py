"""What the actuator did, in every run (issue 32, item 2): summary.json's max_abs_v_applied and
saturated_fraction, the terminal line past 1 % of the points at a limit, and a v axis that stays
readable when the command diverges."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pptc.figures.run_figures import readable_command_axis

ROOT = Path(__file__).resolve().parent.parent


def _run(tmp_path, scenario, *sets, stop="3"):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "pptc.cli", "run", str(ROOT / "scenarios" / scenario), "--out", str(out), "--stop", stop]
    for s in sets:
        args += ["--set", s]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600)
    return proc, json.loads((out / "summary.json").read_text()), out


def test_a_run_whose_command_sits_at_the_limits_says_so(tmp_path):
    """motor-link with k2 = k3 = 20 winds its command up past the 24 V actuator: the applied v is the
    limit, the share of clipped points is what results.csv shows, and one line says so."""
    proc, s, out = _run(tmp_path, "motor-link.toml", "controller.k2=20", "controller.k3=20")
    assert s["max_abs_v_applied"] == 24.0 and s["max_abs_v"] > 1e3
    import csv
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    v = np.array([float(r["controller.v"]) for r in rows])
    applied = np.array([float(r["plant.v_applied"]) for r in rows])
    assert np.max(np.abs(applied)) == 24.0
    assert s["saturated_fraction"] == pytest.approx(np.count_nonzero(v != applied) / len(rows), abs=1e-12)
    assert s["saturated_fraction"] > 0.01
    assert "actuator at a limit (range or rate) at" in proc.stdout
    assert (out / "v_aleph.png").stat().st_size > 0


def test_a_run_without_limits_reports_none_and_no_line(tmp_path):
    proc, s, _ = _run(tmp_path, "example2.toml", stop="1")
    assert proc.returncode == 0, proc.stderr
    assert s["max_abs_v_applied"] is None and s["saturated_fraction"] is None
    assert "actuator at a limit" not in proc.stdout


def test_the_command_axis_stays_within_the_actuator():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    v = np.concatenate([np.sin(np.linspace(0, 10, 500)), [1e23, np.inf, -1e30]])
    ax.plot(v)
    note = readable_command_axis(ax, v, np.clip(v, -2, 2), {"v_min": -2.0, "v_max": 2.0})
    assert ax.get_ylim() == (-3.0, 3.0) and "3 of 503 points" in note
    plain = np.sin(np.linspace(0, 10, 500))
    fig2, ax2 = plt.subplots()
    ax2.plot(plain)
    assert readable_command_axis(ax2, plain, None, {}) == ""      # nothing beyond: the axis is left alone
    plt.close("all")


def test_the_controllers_signals_take_the_plants_units_on_the_figures():
    from pptc.figures.run_figures import plant_units

    sig = {"y": "plant.x1", "e1": "controller.e1", "omega": "controller.omega", "v": "controller.v",
           "v_applied": "plant.v_applied", "yr": "controller.yr"}
    units = {"plant.x1": "rad", "controller.e1": "1", "controller.v": "1", "plant.v_applied": "V",
             "controller.yr": "deg"}
    got = plant_units(units, sig)
    assert got["controller.e1"] == "rad" and got["controller.omega"] == "rad" and got["controller.v"] == "V"
    assert got["controller.yr"] == "deg"                 # a unit the controller declares stays
    assert plant_units({"controller.e1": "1"}, sig) == {"controller.e1": "1"}     # the plant has none: unchanged
