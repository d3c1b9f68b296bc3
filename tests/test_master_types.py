"""The master on FMUs of the kinds found outside: every FMI 2.0 variable type, start values of
initial="exact"/"approx" variables, an event-like state reset, an FMU that asks to terminate;
checked against fmpy.simulate_fmu value for value and through ``pptc run``."""

import csv
import json

import numpy as np
import pytest

from pptc.cli import main
from pptc.errors import ConfigurationError
from pptc.master import Connection, CoSimulation, Experiment, InstanceSpec, System

from toml_writer import dumps

ORDERS = ["gauss-seidel", "jacobi"]
LABEL = 'x,"y"\nz'                         # a comma, quotes and a line break: csv must quote it


def _run(system, order, experiment):
    """Rows [t, *record] as the observer sees them, and the termination (or None)."""
    rows = []
    with CoSimulation(system, order) as sim:
        slots = [sim.slot(r) for r in system.record]
        sim.initialize(experiment)
        sim.run(experiment, lambda k, t, vals: rows.append([t] + [vals[s] for s in slots]))
    return rows, sim.termination


def _fmpy(path, stop, step, start_values, output):
    from fmpy import simulate_fmu

    res = simulate_fmu(str(path), stop_time=stop, step_size=step, output_interval=step, start_values=start_values,
                       output=output)
    return [[float(r[0])] + [r[name].item() for name in output] for r in res]


# fmpy passes the step as (n + 1) h - n h, which is not always h to the last bit; the master passes
# h. An FMU whose state depends on the step size (the ball, Dahlquist) differs by that rounding.
ROUNDING = 1e-12


def _same(master_rows, fmpy_rows, types):
    """Largest difference, value for value (Booleans as 0/1); the row count, the times and the
    strings must agree exactly."""
    assert len(master_rows) == len(fmpy_rows)
    assert [r[0] for r in master_rows] == [r[0] for r in fmpy_rows]
    worst = 0.0
    for a, b in zip(master_rows, fmpy_rows):
        for x, y, kind in zip(a, b, ["Real"] + types):
            if kind == "String":
                assert x == y
            else:
                worst = max(worst, abs(float(x) - float(y)))
    return worst


# -- every type ----------------------------------------------------------------------------------
TYPE_OUT = ["count", "i_out", "b_out", "mode_out", "r_out"]
TYPE_KINDS = ["Integer", "Integer", "Boolean", "Enumeration", "Real"]


@pytest.mark.parametrize("order", ORDERS)
def test_every_type_against_fmpy(third_party_fmus, order):
    params = {"n_par": 2, "flag_par": True, "label": LABEL, "mode_par": 2}
    start = {"i_in": 5, "b_in": True, "s_in": "hi", "mode_in": 0}
    system = System(instances=(InstanceSpec("t", third_party_fmus["types"], params, start),),
                    record=tuple(f"t.{v}" for v in TYPE_OUT + ["s_out"]))
    rows, _ = _run(system, order, Experiment(0.0, 1.0, 0.1))
    ref = _fmpy(third_party_fmus["types"], 1.0, 0.1, {**params, **start}, TYPE_OUT)
    assert _same([r[:-1] for r in rows], ref, TYPE_KINDS) == 0.0
    # fmpy's recorder has no String columns: s_out against its definition
    assert [r[-1] for r in rows] == [f"{LABEL}|hi|{2 * k}" for k in range(11)]
    assert rows[-1][1:6] == [20, 5 * 2 + 20, 0, 2, 0.5 * 20 + 5]     # b_out = True xor True; mode_par fast


@pytest.mark.parametrize("order", ORDERS)
def test_connections_of_every_type(third_party_fmus, order):
    """a feeds b with Integer, Boolean, String and Enumeration connections."""
    system = System(
        instances=(InstanceSpec("a", third_party_fmus["types"], {"label": "A", "mode_par": "slow"}, {"i_in": 1}),
                   InstanceSpec("b", third_party_fmus["types"], {"label": "B", "n_par": 1, "flag_par": True})),
        connections=(Connection("a.i_out", "b.i_in"), Connection("a.b_out", "b.b_in"),
                     Connection("a.s_out", "b.s_in"), Connection("a.mode_out", "b.mode_in")),
        record=("a.i_out", "b.i_out", "b.b_out", "b.s_out", "b.mode_out"))
    rows, _ = _run(system, order, Experiment(0.0, 0.5, 0.1))
    assert len(rows) == 6
    for k, (t, ai, bi, bb, bs, bm) in enumerate(rows):
        assert ai == 3 + 3 * k                             # a: i_in 1 times n_par 3, plus its count 3k
        # Gauss-Seidel: b gets a's outputs of t_k; Jacobi: those of t_{k-1} (of t_0 at k = 0, from
        # the exchange at initialization)
        j = k if order == "gauss-seidel" else max(k - 1, 0)
        assert bi == (3 + 3 * j) + k                       # b: n_par 1, count k
        assert bb == 1                                     # a's False xor b's flag True
        assert bs == f"B|A||{3 * j}|{k}"
        assert bm == 1                                     # a's mode_par slow, passed on


def test_type_mismatches_are_refused_in_one_line(third_party_fmus, tmp_path):
    cases = [
        ((Connection("a.s_out", "b.i_in"),), {}, "connections[0]", "different types"),
        ((Connection("a.i_out", "b.mode_in"),), {}, "connections[0]", "different types"),
        ((), {"label": 3}, "instances.a.parameters.label", "String; 3 (int) does not fit"),
        ((), {"mode_par": "medium"}, "instances.a.parameters.mode_par", "not one of its items (off = 0"),
        ((), {"mode_par": 7}, "instances.a.parameters.mode_par", "not one of its items"),
        ((), {"n_par": "3"}, "instances.a.parameters.n_par", "Integer; '3' (str) does not fit"),
    ]
    for connections, params, where, words in cases:
        system = System(instances=(InstanceSpec("a", third_party_fmus["types"], params), InstanceSpec("b", third_party_fmus["types"])),
                        connections=connections)
        with pytest.raises(ConfigurationError) as info:
            CoSimulation(system)
        assert info.value.where == where and words in str(info.value), (where, str(info.value))
        assert "\n" not in str(info.value)


def _scenario(tmp_path, instances, stop=0.5, step=0.1, order="gauss-seidel", connections=(), name="s"):
    data = {"name": name, "experiment": {"stop": stop, "step": step, "order": order},
            "instances": {k: v for k, v in instances.items()},
            "connections": [{"from": a, "to": b} for a, b in connections]}
    # toml_writer writes top-level keys inline; nested tables as inline tables are valid TOML
    path = tmp_path / f"{name}.toml"
    path.write_text(dumps(data))
    return path


def test_pptc_run_records_every_type_with_the_default_record(third_party_fmus, tmp_path):
    """Before: a String/Enumeration FMU with the default record ended in a traceback (exit 1) and a
    header-only results.csv. Now every output is a column, strings quoted as the csv module does."""
    path = _scenario(tmp_path, {"t": {"fmu": str(third_party_fmus["types"]),
                                      "parameters": {"label": LABEL, "mode_par": "fast", "flag_par": True},
                                      "start": {"s_in": "in", "i_in": 2}}})
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "t.count", "t.i_out", "t.b_out", "t.s_out", "t.mode_out", "t.r_out"]
    assert len(rows) == 1 + 6
    last = rows[-1]
    assert last == ["0.5", "15", str(2 * 3 + 15), "1", f"{LABEL}|in|15", "2", repr(0.5 * 15 + 2)]
    raw = (out / "results.csv").read_text()
    assert '"x,""y""\nz|in|15"' in raw                      # quoted, quotes doubled
    assert json.loads((out / "summary.json").read_text())["rows"] == 6


# -- start values: what FMI 2.0 allows ---------------------------------------------------------
@pytest.mark.parametrize("order", ORDERS)
def test_initial_exact_states_and_the_reset_against_fmpy(third_party_fmus, order):
    """The bouncing ball: h and v are outputs with initial="exact", set as start values (refused
    before: "start values are for inputs"); the state is reset at each impact."""
    out = ["h", "v", "bounces", "impact"]
    start = {"h": 2.0, "v": 1.0}
    system = System(instances=(InstanceSpec("ball", third_party_fmus["ball"], {"e": 0.8}, start),),
                    record=tuple(f"ball.{v}" for v in out))
    rows, _ = _run(system, order, Experiment(0.0, 3.0, 0.01))
    ref = _fmpy(third_party_fmus["ball"], 3.0, 0.01, {"e": 0.8, **start}, out)
    assert _same(rows, ref, ["Real", "Real", "Integer", "Boolean"]) <= ROUNDING
    assert [r[3:] for r in rows] == [[r[3], int(r[4])] for r in ref]       # the resets at the same steps
    assert rows[0][1:3] == [2.0, 1.0]
    assert rows[-1][3] >= 3                                  # three resets at least
    jumps = [k for k in range(1, len(rows)) if rows[k][2] > 0 > rows[k - 1][2]]
    assert len(jumps) == rows[-1][3] and all(rows[k][4] == 1 for k in jumps)


@pytest.mark.parametrize("order", ORDERS)
def test_initial_exact_and_approx_start_values_against_fmpy(third_party_fmus, order):
    out = ["x", "der_x", "guess_used"]
    system = System(instances=(InstanceSpec("d", third_party_fmus["dahlquist"], {"k": 2.0}, {"x": 3.0, "guess": 0.25}),),
                    record=tuple(f"d.{v}" for v in out))
    rows, _ = _run(system, order, Experiment(0.0, 1.0, 0.1))
    ref = _fmpy(third_party_fmus["dahlquist"], 1.0, 0.1, {"k": 2.0, "x": 3.0, "guess": 0.25}, out)
    assert _same(rows, ref, ["Real", "Real", "Real"]) <= ROUNDING
    x = 3.0 * (1 - 2.0 * 0.1) ** np.arange(11)
    assert np.max(np.abs(np.array([r[1] for r in rows]) - x)) <= 1e-12
    assert rows[0][3] == 0.25                 # initial approx: set before initialization mode


@pytest.mark.parametrize("name, words", [
    ("der_x", "causality output, variability continuous, initial calculated"),
    ("revision", "variability constant"),
    ("k", "d.k is a parameter; set it under parameters"),
])
def test_start_values_the_standard_forbids_are_refused(third_party_fmus, name, words):
    system = System(instances=(InstanceSpec("d", third_party_fmus["dahlquist"], {}, {name: 1}),))
    with pytest.raises(ConfigurationError) as info:
        CoSimulation(system)
    assert info.value.where == f"instances.d.start.{name}" and words in str(info.value), str(info.value)
    assert "\n" not in str(info.value)


# -- an FMU that asks to terminate -----------------------------------------------------------------
@pytest.mark.parametrize("order", ORDERS)
def test_terminate_request_ends_the_run_like_fmpy(third_party_fmus, order):
    out = ["n", "y", "stopped"]
    system = System(instances=(InstanceSpec("s", third_party_fmus["stopper"], {"stop_at": 0.55}),),
                    record=tuple(f"s.{v}" for v in out))
    rows, termination = _run(system, order, Experiment(0.0, 1.0, 0.1))
    ref = _fmpy(third_party_fmus["stopper"], 1.0, 0.1, {"stop_at": 0.55}, out)
    assert _same(rows, ref, ["Integer", "Real", "Boolean"]) == 0.0
    assert termination is not None and termination.instance == "s"
    # the step from 0.5 did not happen: fmi2LastSuccessfulTime 0.5, the last row holds stopped
    assert [r[0] for r in rows][-2:] == pytest.approx([0.5, 0.5]) and rows[-1][3] == 1 and rows[-2][3] == 0


@pytest.mark.parametrize("order", ORDERS)
def test_terminate_request_through_pptc_run(third_party_fmus, tmp_path, order):
    """Before: reported as an FMU failure (exit 4), the last row lost. Now: status terminated,
    exit 0, the final row recorded; the other instances complete the step."""
    path = _scenario(tmp_path, {"s": {"fmu": str(third_party_fmus["stopper"]), "parameters": {"stop_at": 0.55}},
                                "src": {"fmu": str(third_party_fmus["source"])},
                                "lag": {"fmu": str(third_party_fmus["lag"])}},
                     stop=1.0, order=order, connections=[("src.u", "lag.u")])
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "terminated" and "s asked to terminate" in summary["message"]
    assert summary["steps"] == 6 and summary["t_end"] == pytest.approx(0.5) and summary["failed_instance"] is None
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == summary["rows"] == 7
    assert rows[-1]["s.stopped"] == "1" and rows[-2]["s.stopped"] == "0"
    # the source stepped to 0.6 with the others: its output is 0.6 in the final row
    assert float(rows[-1]["src.u"]) == pytest.approx(0.6)


def test_a_discard_with_an_error_message_stays_a_failure(third_party_fmus, tmp_path):
    """pythonfmu 0.7.0 answers fmi2Terminated = true after every discard; one that logged an error
    (as the project's controller does at a bound violation) is still a failure (exit 4)."""
    path = _scenario(tmp_path, {"src": {"fmu": str(third_party_fmus["source"])},
                                "bad": {"fmu": str(third_party_fmus["failing"]), "parameters": {"fail_at": 0.3}}},
                     stop=1.0, connections=[("src.u", "bad.u")])
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and "failing on purpose at t = 0.3" in summary["message"]


def test_ssp_parameters_of_every_type(third_party_fmus, tmp_path):
    from xml.etree import ElementTree as ET

    from pptc.config.scenario import load_scenario
    from pptc.export.ssp import build_ssd

    path = _scenario(tmp_path, {"t": {"fmu": str(third_party_fmus["types"]),
                                      "parameters": {"label": LABEL, "mode_par": "fast", "flag_par": True,
                                                     "n_par": 4}}})
    sc = load_scenario(path)
    tree, _ = build_ssd(sc, {"t": third_party_fmus["types"]})
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}

    def parameters(root):
        return {p.get("name"): (p[0].tag.split("}")[1], p[0].get("value")) for p in root.iter("{%s}Parameter" % ns["ssv"])}

    want = {"label": ("String", LABEL), "mode_par": ("Integer", "2"), "flag_par": ("Boolean", "true"),
            "n_par": ("Integer", "4")}
    assert parameters(tree.getroot()) == want
    # the bytes written into the archive parse back to the same values (the String's quotes and markup escaped)
    assert parameters(ET.fromstring(ET.tostring(tree.getroot(), encoding="utf-8", xml_declaration=True))) == want


def test_export_container_takes_string_and_enumeration_parameters(third_party_fmus, tmp_path):
    """A String parameter and an Enumeration given by item name (both valid in scenarios) gave
    "could not convert string to float"; the container now runs them as pptc run does."""
    from fmpy import simulate_fmu

    params = {"label": LABEL, "mode_par": "fast", "flag_par": True, "n_par": 3}
    path = _scenario(tmp_path, {"t": {"fmu": str(third_party_fmus["types"]), "parameters": params}})
    target = tmp_path / "types.fmu"
    assert main(["export-container", str(path), "-o", str(target)]) == 0
    res = simulate_fmu(str(target), stop_time=0.5, step_size=0.1, output=["t.mode_out", "t.i_out"])
    assert list(res["t.mode_out"]) == [2] * len(res)                 # "fast" = 2 reached the component
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"]) == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["t.i_out"]) for r in rows] == [int(v) for v in res["t.i_out"]]


def test_export_ssp_refuses_what_xml_cannot_hold_and_keeps_the_rest(third_party_fmus, tmp_path, capsys):
    """A control character in a String parameter gave exit 0 and an SSD that is not well-formed XML:
    one line naming the key, exit 2, no archive. A line break and quotes are XML
    and round-trip."""
    import zipfile
    from xml.etree import ElementTree as ET

    bad = _scenario(tmp_path, {"t": {"fmu": str(third_party_fmus["types"]), "parameters": {"label": "a\x01b"}}},
                    name="bad")
    target = tmp_path / "bad.ssp"
    assert main(["export-ssp", str(bad), "-o", str(target)]) == 2
    err = capsys.readouterr().err
    assert "instances.t.parameters.label" in err and "U+0001" in err and len(err.strip().splitlines()) == 1
    assert not target.exists()
    good = _scenario(tmp_path, {"t": {"fmu": str(third_party_fmus["types"]), "parameters": {"label": LABEL}}},
                     name="good")
    assert main(["export-ssp", str(good), "-o", str(tmp_path / "good.ssp")]) == 0
    with zipfile.ZipFile(tmp_path / "good.ssp") as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    values = [e.get("value") for e in root.iter("{http://ssp-standard.org/SSP1/SystemStructureParameterValues}String")]
    assert values == [LABEL]
