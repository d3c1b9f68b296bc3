"""The FMI master on FMUs that are not this project's: closed-form answers, orders, checks, cleanup."""

import math
import os

import numpy as np
import pytest

from pptc.errors import ConfigurationError, FmuCallError
from pptc.master import Connection, CoSimulation, Experiment, InstanceSpec, System

TAU, SLOPE, GAIN, H = 0.5, 1.0, 2.0, 0.01


def _chain(third_party_fmus, record=("lag.x", "gain.y", "source.u")):
    return System(
        instances=(InstanceSpec("source", third_party_fmus["source"], {"slope": SLOPE}),
                   InstanceSpec("gain", third_party_fmus["gain"], {"gain": GAIN}),
                   InstanceSpec("lag", third_party_fmus["lag"], {"tau": TAU})),
        connections=(Connection("source.u", "gain.u"), Connection("gain.y", "lag.u")),
        record=record)


def _run(system, order, experiment):
    rows = []
    with CoSimulation(system, order) as sim:
        slots = [sim.slot(r) for r in system.record]
        sim.initialize(experiment)
        sim.run(experiment, lambda k, t, vals: rows.append([t] + [vals[s] for s in slots]))
        dirs = [inst.dir for inst in sim.instances.values()]
    assert all(os.path.isdir(d) for d in dirs)             # extracted once, kept for the next run
    return np.array(rows)


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
def test_source_gain_lag_matches_closed_form(third_party_fmus, order):
    exp = Experiment(0.0, 2.0, H)
    rows = _run(_chain(third_party_fmus), order, exp)
    t = rows[:, 0]
    assert np.array_equal(t, H * np.arange(201))           # t_k = k h from the step counter
    # the lag's input over [t_k, t_k + h]: 2 u(t_k) in Gauss-Seidel; Jacobi reads the gain's output
    # computed from the u it received at t_{k-1}
    held = GAIN * SLOPE * (t if order == "gauss-seidel" else np.maximum(t - H, 0.0))
    x = np.zeros_like(t)
    e = math.exp(-H / TAU)
    for k in range(len(t) - 1):
        x[k + 1] = held[k] + (x[k] - held[k]) * e
    assert np.max(np.abs(rows[:, 1] - x)) <= 1e-12
    # and the continuous answer x = 2s(t - tau) + 2s tau exp(-t/tau), to within the hold's O(h)
    cont = GAIN * SLOPE * (t - TAU + TAU * np.exp(-t / TAU))
    assert np.max(np.abs(rows[:, 1] - cont)) <= 2 * GAIN * SLOPE * H


def test_gauss_seidel_stages_follow_the_dependencies(third_party_fmus):
    with CoSimulation(_chain(third_party_fmus), "gauss-seidel") as sim:
        plan = [(s.kind, s.instance, s.variables) for s in sim.plan.stages]
    assert plan == [("get", "source", ["u"]), ("get", "lag", ["x"]), ("set", "gain", ["u"]),
                    ("get", "gain", ["y"]), ("set", "lag", ["u"])]


def test_jacobi_reads_everything_first(third_party_fmus):
    with CoSimulation(_chain(third_party_fmus), "jacobi") as sim:
        kinds = [s.kind for s in sim.plan.stages]
    assert kinds == ["get", "get", "get", "set", "set"]


@pytest.mark.parametrize("order, first_row", [("gauss-seidel", [1.0, 2.0, 4.0]), ("jacobi", [1.0, 2.0, 0.0])])
def test_the_exchange_at_the_start_follows_the_order(third_party_fmus, order, first_row):
    """source -> gain -> gain2 from t = 1 (u = 1): Gauss-Seidel's exchanges in initialization mode
    and at t_0 go along the dependencies (gain2.y = 2 * 2 * u); Jacobi's are Jacobi exchanges
    (outputs, then inputs), each carrying a value one connection further: after the one in
    initialization mode and the one at t_0, gain2.y is still computed from its start input 0.
    docs/interop.md, "Master algorithms", says the same."""
    system = System(
        instances=(InstanceSpec("source", third_party_fmus["source"], {"slope": SLOPE}),
                   InstanceSpec("gain", third_party_fmus["gain"], {"gain": GAIN}),
                   InstanceSpec("gain2", third_party_fmus["gain"], {"gain": GAIN})),
        connections=(Connection("source.u", "gain.u"), Connection("gain.y", "gain2.u")),
        record=("source.u", "gain.y", "gain2.y"))
    rows = _run(system, order, Experiment(1.0, 1.0 + 3 * H, H))
    assert rows[0, 1:].tolist() == first_row
    if order == "jacobi":       # a step of delay per connection: gain2.y(t_k) = 2 * 2 * u(t_{k-2}) from t_2 on
        assert rows[1, 3] == GAIN * GAIN * SLOPE * rows[0, 0]
        assert rows[2:, 3].tolist() == pytest.approx((GAIN * GAIN * SLOPE * rows[:-2, 0]).tolist(), abs=1e-12)


def test_algebraic_loop_is_refused_in_gauss_seidel_only(third_party_fmus):
    system = System(
        instances=(InstanceSpec("a", third_party_fmus["gain"]), InstanceSpec("b", third_party_fmus["gain"])),
        connections=(Connection("a.y", "b.u"), Connection("b.y", "a.u")), record=("a.y",))
    with pytest.raises(ConfigurationError, match="algebraic loop"):
        CoSimulation(system, "gauss-seidel")
    rows = _run(system, "jacobi", Experiment(0.0, 0.05, H))
    assert np.all(rows[:, 1] == 0.0)


@pytest.mark.parametrize("connections, where, words", [
    ((Connection("sauce.u", "gain.u"),), "connections[0].from", ["unknown instance 'sauce'", "'source'"]),
    ((Connection("source.uu", "gain.u"),), "connections[0].from", ["no variable 'uu'", "did you mean 'u'"]),
    ((Connection("source.u", "lag.x"),), "connections[0].to", ["lag.x is not an input"]),
    ((Connection("gain.u", "lag.u"),), "connections[0].from", ["gain.u is not an output"]),
    ((Connection("source.u", "lag.u"), Connection("gain.y", "lag.u")), "connections[1].to", ["two sources"]),
    ((Connection("source", "lag.u"),), "connections[0].from", ["instance.variable"]),
])
def test_bad_connections_name_the_item(third_party_fmus, connections, where, words):
    system = System(instances=(InstanceSpec("source", third_party_fmus["source"]), InstanceSpec("gain", third_party_fmus["gain"]),
                               InstanceSpec("lag", third_party_fmus["lag"])), connections=connections)
    with pytest.raises(ConfigurationError) as info:
        CoSimulation(system)
    assert info.value.where == where
    for w in words:
        assert w in str(info.value)


def test_parameter_that_is_not_a_parameter(third_party_fmus):
    system = System(instances=(InstanceSpec("lag", third_party_fmus["lag"], {"x": 1.0}),))
    with pytest.raises(ConfigurationError, match="lag.x is not a parameter") as info:
        CoSimulation(system)
    assert info.value.where == "instances.lag.parameters.x"
    system = System(instances=(InstanceSpec("lag", third_party_fmus["lag"], {"taux": 1.0}),))
    with pytest.raises(ConfigurationError, match="did you mean 'tau'"):
        CoSimulation(system)


@pytest.mark.parametrize("mode, status", [(0, 2), (1, 4)])
def test_failure_stops_the_run_and_everything_is_released(third_party_fmus, mode, status):
    system = System(
        instances=(InstanceSpec("source", third_party_fmus["source"]),
                   InstanceSpec("bad", third_party_fmus["failing"], {"fail_at": 0.3, "mode": mode}),
                   InstanceSpec("lag", third_party_fmus["lag"])),
        connections=(Connection("source.u", "bad.u"), Connection("bad.y", "lag.u")), record=("lag.x",))
    exp = Experiment(0.0, 1.0, 0.1)
    times = []
    sim = CoSimulation(system)
    with pytest.raises(FmuCallError) as info:
        with sim:
            sim.initialize(exp)
            sim.run(exp, lambda k, t, vals: times.append(t))
    exc = info.value
    assert exc.instance == "bad" and exc.function == "fmi2DoStep" and exc.status == status
    assert exc.time == pytest.approx(0.3) and "failing on purpose at t = 0.3" in str(exc)
    assert times[-1] == pytest.approx(0.3)                 # the rows up to the failure were delivered
    assert sim.instances == {}                              # all closed


def test_experiment_steps_from_an_integer_counter():
    assert Experiment(0.0, 50.0, 1e-3).steps == 50000
    assert Experiment(0.0, 1.0, 0.1).steps == 10
    assert Experiment(0.0, 1.05, 0.1).steps == 10
    with pytest.raises(ValueError, match="step"):
        Experiment(0.0, 1.0, 0.0).validate()
    with pytest.raises(ValueError, match="stop"):
        Experiment(1.0, 1.0, 0.1).validate()
