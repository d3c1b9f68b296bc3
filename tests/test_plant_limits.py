"""Actuator limits of plant descriptions: v_min, v_max, v_rate_max on v before the
hysteresis, at the communication points; FMU parameters; the output v_applied; the limiter's memory in
the FMU state; checked at build and at initialization."""

import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu

from fmu_harness import Instance
from pptc.cli import main
from pptc.plant import ActuatorLimiter, DescriptionError, HystereticPlant, StrictFeedbackModel, parse_description

H = 1e-3
LIMITED = {"name": "Limited2", "f": ["0", "-x1 - x2"], "v_min": -2.0, "v_max": 3.0, "v_rate_max": 50.0}


def _clip_formula(v, t, v_min, v_max, rate):
    """The limiter's formula with numpy: a_0 = clip(v_0, range); a_k = clip(clip(v_k, a_(k-1) -+ R dt), range)."""
    applied = np.empty_like(v)
    applied[0] = np.clip(v[0], v_min, v_max)
    for k in range(1, len(v)):
        room = rate * (t[k] - t[k - 1])
        applied[k] = np.clip(np.clip(v[k], applied[k - 1] - room, applied[k - 1] + room), v_min, v_max)
    return applied


def _plant_times(t):
    """The times a plant stepped at ``t`` (from t[0]) by H has at its points: t_0, then t_(k-1) + H."""
    return np.concatenate([t[:1], t[:-1] + H])


def _command(t):
    return 6.0 * np.sin(3.0 * t) + 2.0 * np.sign(np.sin(17.0 * t))


def test_the_limiter_is_the_clip_formula():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(1e-4, 5e-2, size=3000))     # uneven communication points
    v = _command(t) + rng.normal(scale=0.5, size=t.size)
    limiter = ActuatorLimiter(-2.0, 3.0, 50.0)
    got = np.array([limiter.apply(float(vk), float(tk)) for vk, tk in zip(v, t)])
    want = _clip_formula(v, t, -2.0, 3.0, 50.0)
    assert np.array_equal(got, want)
    assert np.sum(got == 3.0) > 10 and np.sum(got == -2.0) > 10     # both ends of the range were hit
    rate_limited = np.isclose(np.abs(np.diff(got)), 50.0 * np.diff(t), rtol=1e-12, atol=0.0)
    assert rate_limited.sum() > 100 and np.all(np.abs(np.diff(got)) <= 50.0 * np.diff(t) * (1 + 1e-12))


def test_a_limit_not_given_is_no_limit():
    only_rate = ActuatorLimiter(v_rate_max=10.0)
    assert only_rate.apply(100.0, 0.0) == 100.0 and only_rate.apply(-100.0, 0.1) == 99.0
    only_max = ActuatorLimiter(v_max=1.0)
    assert only_max.apply(-1e9, 0.0) == -1e9 and only_max.apply(5.0, 1e-9) == 1.0


def test_the_plant_applies_the_limits_before_the_hysteresis():
    desc = parse_description(LIMITED)
    limited = HystereticPlant(StrictFeedbackModel(desc))
    free = HystereticPlant(StrictFeedbackModel(parse_description({"name": "Free2", "f": LIMITED["f"]})))
    t = H * np.arange(2000)
    v = _command(t)
    applied = _clip_formula(v, _plant_times(t), -2.0, 3.0, 50.0)
    for k in range(len(t)):
        assert limited.applied_for(v[k]) == applied[k]
        assert limited.aleph_for(v[k]) == free.aleph_for(applied[k])
        assert limited.set_input(v[k]) == free.set_input(applied[k])
        assert limited.step(t[k], H) == free.step(t[k], H)
    assert not np.array_equal(applied, v)


@pytest.mark.parametrize("changes, where, message", [
    ({"v_min": 3.0}, "v_max", "must be > v_min"),
    ({"v_max": -5.0}, "v_max", "must be > v_min"),
    ({"v_rate_max": 0.0}, "v_rate_max", "must be > 0"),
    ({"v_rate_max": -1.0}, "v_rate_max", "must be > 0"),
    ({"v_min": "1"}, "v_min", "must be a number"),
    ({"v_max": float("inf")}, "v_max", "finite"),
    ({"v_rate": 1.0}, "v_rate", "did you mean 'v_rate_max'?"),
    ({"parameters": {"v_max": 1.0}}, "parameters.v_max", "reserved"),
    ({"parameters": {"v_applied": 1.0}}, "parameters.v_applied", "reserved"),
])
def test_limit_errors_at_build_name_the_key(changes, where, message):
    with pytest.raises(DescriptionError) as info:
        parse_description({**LIMITED, **changes}, "lim.toml")
    err = info.value
    assert err.where == where and message in err.problem and "\n" not in str(err), str(err)


def _build(tmp_path, fmi=2, name="Limited2", extra=""):
    tmp_path.mkdir(parents=True, exist_ok=True)
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\nf = ["0", "-x1 - x2"]\nv_min = -2.0\nv_max = 3.0\nv_rate_max = 50.0\n{extra}')
    assert main(["build", "--plant", str(path), "--out", str(tmp_path / "fmus"), "--quiet", "--fmi", str(fmi)]) == 0
    return tmp_path / "fmus" / f"{name}.fmu"        # --out names the folder, FMI 3.0 too


def _drive(inst, v, k0=0):
    vr_v, vr_out = inst.vr(["v"]), inst.vr(["v_applied", "aleph", "x1", "x2"])
    rows = []
    for k, vk in enumerate(v, start=k0):
        inst.fmu.setReal(vr_v, [float(vk)])
        rows.append(tuple(inst.fmu.getReal(vr_out)))
        inst.fmu.doStep(k * H, H)
    return rows


def test_the_fmu_applies_the_clip_formula_and_has_the_limits_as_parameters(tmp_path):
    fmu = _build(tmp_path)
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    by_name = {v.name: v for v in md.modelVariables}
    assert all(by_name[k].causality == "parameter" for k in ("v_min", "v_max", "v_rate_max"))
    assert float(by_name["v_rate_max"].start) == 50.0 and by_name["v_applied"].causality == "output"
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps["v_applied"] == ["v"] and deps["aleph"] == ["v"]
    t = H * np.arange(1500)
    v = _command(t)
    with Instance(fmu, "lim", {"v_rate_max": 30.0, "v_max": 2.5}) as inst:
        rows = _drive(inst, v)
    got = np.array([r[0] for r in rows])
    assert np.array_equal(got, _clip_formula(v, _plant_times(t), -2.0, 2.5, 30.0))


def test_the_fmu_state_holds_the_limiter_memory(tmp_path):
    """Save, run 300 steps, restore, run them again: the same bits (the rate limit at the restore point
    depends on the applied value before it); also serialized into a fresh instance."""
    fmu = _build(tmp_path)
    t = H * np.arange(1300)
    v = _command(t)
    with Instance(fmu, "a") as inst:
        _drive(inst, v[:1000])
        state = inst.fmu.getFMUstate()
        first = _drive(inst, -v[1000:], k0=1000)
        _drive(inst, v[:50], k0=1300)           # move the limiter's memory elsewhere
        inst.fmu.setFMUstate(state)
        again = _drive(inst, -v[1000:], k0=1000)
        blob = inst.fmu.serializeFMUstate(state)
        inst.fmu.freeFMUstate(state)
    assert again == first
    assert abs(first[0][0] - (-v[1000])) > 1.0     # the first applied value after the restore is rate-limited
    with Instance(fmu, "b") as fresh:
        _drive(fresh, np.zeros(10))
        restored = fresh.fmu.deSerializeFMUstate(blob)
        fresh.fmu.setFMUstate(restored)
        assert _drive(fresh, -v[1000:], k0=1000) == first
        fresh.fmu.freeFMUstate(restored)


@pytest.mark.parametrize("start, named", [({"v_rate_max": -1.0}, "v_rate_max"), ({"v_min": 4.0}, "v_max"),
                                          ({"v_max": float("nan")}, "v_max")])
def test_limits_are_checked_at_initialization(tmp_path, start, named):
    fmu = _build(tmp_path)
    with Instance(fmu, "bad", initialize=False) as inst:
        with pytest.raises(FMICallException):
            inst.initialize(start)
        errors = [r.message for r in inst.log.records if r.status >= 3]
        assert errors[0].startswith(f"invalid parameter: actuator limit {named} must") and "\n" not in errors[0], errors


def test_a_plant_without_limits_has_no_limit_variables(tmp_path):
    path = tmp_path / "Free2.toml"
    path.write_text('name = "Free2"\nf = ["0", "-x1 - x2"]\n')
    assert main(["build", "--plant", str(path), "--out", str(tmp_path), "--quiet"]) == 0
    names = {v.name for v in read_model_description(str(tmp_path / "Free2.fmu")).modelVariables}
    assert not names & {"v_min", "v_max", "v_rate_max", "v_applied"} and {"v", "aleph", "x2_0"} <= names


def test_the_fmi3_fmu_limits_as_the_fmi2_one(tmp_path):
    from fmpy import simulate_fmu

    t = H * np.arange(2501)
    signal = np.array(list(zip(t, _command(t))), dtype=[("time", np.float64), ("v", np.float64)])
    results = []
    for fmi in (2, 3):
        fmu = _build(tmp_path / f"fmi{fmi}", fmi)
        assert validate_fmu(str(fmu)) == []
        res = simulate_fmu(str(fmu), stop_time=2.5, step_size=H, output_interval=H, input=signal,
                           output=["v_applied", "x1", "x2"])
        results.append(np.column_stack([res[c] for c in ("v_applied", "x1", "x2")]))
    assert np.array_equal(results[0], results[1]) and math.isfinite(results[0].sum())
    assert np.max(results[0][:, 0]) == 3.0 and np.min(results[0][:, 0]) == -2.0
