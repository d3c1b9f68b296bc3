"""The FMUs run through fmpy against the in-process models they wrap."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

from pptc.controller import SampledController, preset
from fmu_harness import Instance, closed_loop, paper_design
from pptc.plant import BacklashHysteresis, HystereticPlant, make_model
from pptc.oracle import make_case, simulate_sampled

H = 1e-3


def _recorded_input(n_steps, seed=5):
    """A rich ZOH command: sines plus steps plus noise, as the controller would produce."""
    rng = np.random.default_rng(seed)
    t = H * np.arange(n_steps + 1)
    v = 8 * np.sin(2.0 * t) + 3 * np.sign(np.sin(7.0 * t)) + rng.normal(scale=0.5, size=t.size)
    return t, v


@pytest.mark.parametrize("name, model, n", [("PptcPlantExample1", "example1", 3), ("PptcPlantExample2", "example2", 2)])
def test_plant_fmu_alone_matches_in_process(built_fmus, name, model, n):
    n_steps = 2000
    t, v = _recorded_input(n_steps)
    signal = np.array(list(zip(t, v)), dtype=[("time", np.float64), ("v", np.float64)])
    outputs = [f"x{i}" for i in range(1, n + 1)] + ["y", "aleph"]
    res = simulate_fmu(str(built_fmus[name]), start_time=0.0, stop_time=n_steps * H, step_size=H, output_interval=H,
                       input=signal, output=outputs)
    assert len(res) == n_steps + 1
    assert np.array_equal(res["time"], t)
    plant = HystereticPlant(make_model(model), BacklashHysteresis())
    # fmpy sets v(0) during initialization: at t = 0 aleph is already the preview for v(0)
    ref = [tuple(plant.x) + (plant.x[0], plant.aleph_for(v[0]))]
    for k in range(n_steps):
        plant.set_input(v[k])
        plant.step(k * H, H)
        ref.append(tuple(plant.x) + (plant.x[0], plant.aleph))
    ref = np.array(ref)
    got = np.column_stack([res[o] for o in outputs])
    assert np.max(np.abs(got - ref)) <= 1e-12


@pytest.mark.parametrize("name, case, n", [("PptcControllerN3", "example1", 3), ("PptcControllerN2", "example2", 2)])
def test_controller_fmu_alone_on_recorded_states(built_fmus, name, case, n):
    rec = simulate_sampled(make_case(case), H, 3.0)
    ctrl = SampledController(preset(case))
    outs = ["v", "e1", "zeta1", "omega", "bound_ratio"] + [f"z{i}" for i in range(2, n + 1)] + \
           [f"theta{i}_norm" for i in range(1, n + 1)]
    worst = 0.0
    with Instance(built_fmus[name], "ctrl", paper_design(case)) as fmu:
        xvr, ovr = fmu.vr([f"x{i}" for i in range(1, n + 1)]), fmu.vr(outs)
        for k, t in enumerate(rec.time):
            x = list(rec.x[k])
            fmu.fmu.setReal(xvr, x)
            got = fmu.fmu.getReal(ovr)
            norms = ctrl.theta_norms()
            o = ctrl.output(t, x)
            want = [o.v, o.e1, o.zeta1, o.omega, o.ratio] + o.z[1:] + norms
            worst = max(worst, max(abs(a - b) / max(1.0, abs(b)) for a, b in zip(got, want)))
            fmu.fmu.doStep(t, H)
            ctrl.advance(H)
    assert worst <= 1e-12


def _loop_pair(built_fmus, plant_name, ctrl_name, n, steps, case, tag=""):
    with Instance(built_fmus[plant_name], "plant" + tag) as p, \
            Instance(built_fmus[ctrl_name], "ctrl" + tag, paper_design(case)) as c:
        return np.array(closed_loop(p, c, n, H, steps))


@pytest.mark.parametrize("pair, case, n", [(("PptcPlantExample1", "PptcControllerN3"), "example1", 3),
                                           (("PptcPlantExample2", "PptcControllerN2"), "example2", 2)])
def test_two_fmus_close_the_loop(built_fmus, pair, case, n):
    rows = _loop_pair(built_fmus, *pair, n, 3001, case)
    ref = simulate_sampled(make_case(case), H, 3.0)
    assert np.max(np.abs(rows[:, n + 1] - ref.v)) <= 1e-9
    assert np.max(np.abs(rows[:, n + 2] - ref.aleph)) <= 1e-9
    assert np.max(np.abs(rows[:, n + 3] - ref.e1)) <= 1e-9


def test_two_instances_of_each_fmu_in_one_process(built_fmus):
    """Two closed loops interleaved step by step, with different parameters, do not interfere."""
    design = paper_design("example1")
    variants = [({}, design), ({"iota": 2.0, "Lambda": 0.5}, {**design, "k1": 30.0})]
    refs = []
    for pstart, cstart in variants:
        case = make_case("example1", **({"k": (30.0, 10.0, 25.0)} if pstart else {}))
        if pstart:
            from pptc.plant import HysteresisParameters
            case = type(case)(**{**case.__dict__, "hysteresis": HysteresisParameters(1.0, 2.0, 0.5)})
        refs.append(simulate_sampled(case, H, 1.0))
    insts = []
    try:
        for i, (pstart, cstart) in enumerate(variants):
            insts.append((Instance(built_fmus["PptcPlantExample1"], f"p{i}", pstart),
                          Instance(built_fmus["PptcControllerN3"], f"c{i}", cstart)))
        rows = [[], []]
        for k in range(1001):
            for i, (p, c) in enumerate(insts):
                rows[i] += closed_loop(p, c, 3, H, 1, k0=k)
        for i in range(2):
            got = np.array(rows[i])
            assert np.max(np.abs(got[:, 4] - refs[i].v)) <= 1e-9
        assert np.max(np.abs(np.array(rows[0])[:, 4] - np.array(rows[1])[:, 4])) > 1e-3  # really different
    finally:
        for p, c in insts:
            p.close()
            c.close()


def test_fmu_state_round_trip_is_bit_exact(built_fmus):
    """1,000 steps, save, 500 steps, restore, the same 500 again: identical; also via serialization."""
    with Instance(built_fmus["PptcPlantExample2"], "p") as p, Instance(built_fmus["PptcControllerN2"], "c", paper_design("example2")) as c:
        closed_loop(p, c, 2, H, 1000)
        sp, sc = p.fmu.getFMUstate(), c.fmu.getFMUstate()
        first = closed_loop(p, c, 2, H, 500, k0=1000)
        norms_first = c.get(["theta1_norm", "theta2_norm"])
        p.fmu.setFMUstate(sp)
        c.fmu.setFMUstate(sc)
        second = closed_loop(p, c, 2, H, 500, k0=1000)
        assert second == first
        assert c.get(["theta1_norm", "theta2_norm"]) == norms_first
        bp, bc = p.fmu.serializeFMUstate(sp), c.fmu.serializeFMUstate(sc)
        p.fmu.freeFMUstate(sp)
        c.fmu.freeFMUstate(sc)
    # restore the serialized bytes into fresh instances
    with Instance(built_fmus["PptcPlantExample2"], "p2") as p, Instance(built_fmus["PptcControllerN2"], "c2", paper_design("example2")) as c:
        sp, sc = p.fmu.deSerializeFMUstate(bp), c.fmu.deSerializeFMUstate(bc)
        p.fmu.setFMUstate(sp)
        c.fmu.setFMUstate(sc)
        third = closed_loop(p, c, 2, H, 500, k0=1000)
        assert third == first
        p.fmu.freeFMUstate(sp)
        c.fmu.freeFMUstate(sc)
    assert all(math.isfinite(r[3]) for r in first)


def _each_alone(vrs, get):
    return [get([vr])[0] for vr in vrs]


@pytest.mark.parametrize("plant_name, ctrl_name, case, n", [("PptcPlantExample1", "PptcControllerN3", "example1", 3),
                                                            ("PptcPlantExample2", "PptcControllerN2", "example2", 2)])
def test_every_request_shape_reads_what_single_reads_do(built_fmus, plant_name, ctrl_name, case, n):
    """The adapters compile each distinct request once (pptc.fmus.core.Adapter): a block of outputs in any
    order, with or without the weight norms, mixed with inputs or parameters, reads the values that
    one-variable reads give, and a new read after new inputs or a step is not a stale one."""
    with Instance(built_fmus[plant_name], "plant") as p, Instance(built_fmus[ctrl_name], "ctrl", paper_design(case)) as c:
        law = ["v", "yr", "e1", "zeta1", "omega", "band_lower", "band_upper", "bound_ratio"] + \
              [f"z{i}" for i in range(2, n + 1)]
        norms = [f"theta{i}_norm" for i in range(1, n + 1)]
        xs = [f"x{i}" for i in range(1, n + 1)]
        shapes = [law, law + norms, norms, law[::-1], [law[3]], [norms[-1], law[0]], norms + law[:2],
                  xs + ["v", "k1", "omega"], ["w1"]]
        plant_shapes = [xs, xs[::-1], ["y"], ["aleph"], ["y", "aleph"] + xs, ["hbar", "x1"]]
        for k in range(30):
            t = k * H
            x = p.fmu.getReal(p.vr(xs))
            c.fmu.setReal(c.vr(xs), x)
            for names in shapes:                  # first the shape, then each variable alone: no stale cache
                assert c.fmu.getReal(c.vr(names)) == _each_alone(c.vr(names), c.fmu.getReal), names
            assert c.fmu.getInteger(c.vr(["status"])) == [0]
            assert c.fmu.getInteger(c.vr(["status", "m"])) == [0, paper_design(case)["m"]]
            (v,) = c.fmu.getReal(c.vr(["v"]))
            p.fmu.setReal(p.vr(["v"]), [v])
            for names in plant_shapes:
                assert p.fmu.getReal(p.vr(names)) == _each_alone(p.vr(names), p.fmu.getReal), names
            p.fmu.doStep(t, H)
            c.fmu.doStep(t, H)


def test_requests_of_the_wrong_type_are_refused():
    """A value reference of another type is a TypeError, as in pythonfmu's own accessors (pythonfmu makes
    it fmi2Fatal: tested in-process here)."""
    import importlib

    from pythonfmu import Fmi2Slave

    from pptc.fmus import fmi2_layer

    for module in ("pptc.fmus.controller_fmu", "pptc.fmus.plant_fmu"):
        adapter = importlib.import_module(module).Adapter
        cls = type("Probe", (adapter, fmi2_layer.Fmi2Layer, Fmi2Slave), {})
        fmu = cls(instance_name="probe", resources=".", logger=None, visible=False)
        names = {v.name: vr for vr, v in enumerate(fmu.interface_description.variables)}
        integer = names.get("m")
        real = names["x1"]
        if integer is not None:
            with pytest.raises(TypeError, match=f"valueReference={integer} is not of type Real"):
                fmu.get_floats([real, integer])
            with pytest.raises(TypeError, match=f"valueReference={integer} is not of type Real"):
                fmu.set_floats([integer], [1.0])
        with pytest.raises(TypeError, match=f"valueReference={real} is not of type Integer"):
            fmu.get_integers([real])
        with pytest.raises(TypeError, match="valueReference=999 is not of type Real"):
            fmu.get_floats([999])
        assert fmu.get_floats([]) == []
