"""Controller FMU: the MTN-PPTC controller of order n (spec sections 3-6, 8).

Thin adapter over :class:`controller.SampledController`; no mathematics here.

Variables (value references in this order, stable across builds):

- inputs ``x1``..``xn`` (plant state), ``yr_in`` (reference, used only when
  ``yr_from_input`` is true);
- outputs ``v`` (control command), ``yr``, ``e1``, ``zeta1``, ``omega``,
  ``band_lower``, ``band_upper``, ``bound_ratio`` (|e1| over the band edge),
  ``z2``..``zn``, ``theta1_norm``..``thetan_norm``, ``status`` (Integer:
  0 = ok, 1 = bound violated, 2 = invalid input);
- parameters ``k1..kn``, ``r1..rn``, ``sigma1..sigman``, ``m``, ``w1``, ``w2``,
  ``w3``, ``iota_c``, ``approximator`` (0 = MTN, 1 = RBF), ``rbf_centres1..n``,
  ``rbf_half_width1..n``, ``yr_amplitude``, ``yr_frequency``, ``yr_phase``,
  ``yr_offset``, ``yr_from_input``, ``band`` (0 = symmetric, 1 = asymmetric),
  ``delta``, ``violation_fraction``.

Every output is direct feedthrough of the inputs at the same communication
point: after the inputs are set, reading ``v`` evaluates the law at the current
time with the current weights. ``do_step(t, h)`` advances the weights over the
step with the regressors of that evaluation held (exact update), re-evaluating
first if the inputs or the time changed since.

Failures (see ``fmus/support.py`` for why):

- an invalid parameter or e1(0) outside the band is logged, naming the
  parameter, and fails ``fmi2ExitInitializationMode`` (fmi2Fatal);
- a NaN or infinite input, or a bound violation (|e1| at ``violation_fraction``
  of the band edge), is logged with the time and the values when the outputs
  are evaluated; ``status`` becomes 1 or 2, ``e1``, ``yr``, ``omega``, the band
  edges and ``bound_ratio`` show the offending sample, ``v``, ``zeta1`` and
  ``z_i`` hold their last valid values (tan() is never evaluated past the
  edge), and ``do_step`` is discarded (fmi2Discard) without touching the
  weights.

FMU state: parameters, inputs, time and the controller state (all weights, the
held regressors, the band); serialized as JSON (exact for floats).
"""

import importlib
import json
import math
from pathlib import Path

from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer

_DEFAULTS = {"fmu": "PptcControllerN3", "order": 3, "core": "controller", "support": "fmus.support"}
_VARIANT_PATH = Path(__file__).with_name("pptc_variant.json")
_VARIANT = {**_DEFAULTS, **(json.loads(_VARIANT_PATH.read_text("utf-8")) if _VARIANT_PATH.is_file() else {})}
_core = importlib.import_module(_VARIANT["core"])
_support = importlib.import_module(_VARIANT["support"])
reporting, step_reporting = _support.reporting, _support.step_reporting
STATUS_OK, STATUS_BOUND_VIOLATED, STATUS_INVALID_INPUT = 0, 1, 2

_SCALARS = {  # parameter: (unit, description)
    "w1": ("1", "performance function omega = w1 exp(-w3 t) + w2: w1 (> 0), eq. 10"),
    "w2": ("1", "performance function: final width w2 (> 0), eq. 10"),
    "w3": ("1/s", "performance function: decay rate w3 (> 0), eq. 10"),
    "iota_c": ("1", "designer's nominal hysteresis slope iota (> 0), eq. 69"),
    "yr_amplitude": ("1", "reference y_r = A sin(w t + phi) + offset: amplitude A"),
    "yr_frequency": ("rad/s", "reference: angular frequency w"),
    "yr_phase": ("rad", "reference: phase phi"),
    "yr_offset": ("1", "reference: offset"),
    "delta": ("1", "asymmetric band: the short side delta (> 0), eqs. 11-12"),
    "violation_fraction": ("1", "a bound violation is declared at |e1| >= violation_fraction * band edge"),
}


class ControllerFmu(Fmi2Slave):
    author, license, version = _support.AUTHOR, _support.LICENSE, _support.VERSION
    default_experiment = _support.DEFAULT_EXPERIMENT

    def __init__(self, **kwargs):
        variant = {**_VARIANT, **kwargs.pop("variant", {})}
        super().__init__(**kwargs)
        self.modelName = variant["fmu"]
        n = self.order = int(variant["order"])
        self.description = (f"MTN prescribed-performance adaptive backstepping controller, order n = {n}, for "
                            f"strict-feedback plants with backlash-like hysteresis (generic defaults)")
        base = _core.generic_parameters(n)
        self.params = self._params_from(base)
        self.x = [0.0] * n
        self.yr_in = 0.0
        self.time = 0.0
        self.initialized = False
        self.ctrl = _core.SampledController(base)
        self._out = None   # LawOutput of the last evaluation, None when inputs or time changed
        self._out_time = None
        self._valid = None  # the last LawOutput without failure (held on a failure)
        self._norms = None  # theta norms, None when the weights changed
        self.status = STATUS_OK
        self._failure = None
        self._register(n)

    @staticmethod
    def _params_from(p):
        n = p.order
        d = {}
        for name in ("k", "r", "sigma"):
            d.update({f"{name}{i}": v for i, v in enumerate(getattr(p, name), start=1)})
        d.update({name: getattr(p, name) for name in _SCALARS})
        d.update({f"rbf_centres{i}": c for i, c in enumerate(p.rbf_centres, start=1)})
        d.update({f"rbf_half_width{i}": w for i, w in enumerate(p.rbf_half_widths, start=1)})
        d.update({"m": p.m, "approximator": _core.APPROXIMATORS.index(p.approximator),
                  "band": _core.BANDS.index(p.band), "yr_from_input": False})
        assert len([k for k in d if k[-1].isdigit() and k.startswith("k")]) == n
        return d

    def _controller_parameters(self):
        p, n = self.params, self.order
        for name, choices in (("approximator", _core.APPROXIMATORS), ("band", _core.BANDS)):
            if p[name] not in range(len(choices)):
                options = ", ".join(f"{i} = {c}" for i, c in enumerate(choices))
                raise ValueError(f"parameter {name} must be one of {options}; got {p[name]}")
        seq = lambda name: tuple(p[f"{name}{i}"] for i in range(1, n + 1))  # noqa: E731
        return _core.ControllerParameters(
            k=seq("k"), r=seq("r"), sigma=seq("sigma"), m=p["m"], approximator=_core.APPROXIMATORS[p["approximator"]],
            rbf_centres=seq("rbf_centres"), rbf_half_widths=seq("rbf_half_width"), band=_core.BANDS[p["band"]],
            **{name: p[name] for name in _SCALARS})

    # -- variables --------------------------------------------------------------------------
    def _register(self, n):
        Real = _support.UnitReal
        for i in range(n):
            self.register_variable(Real(f"x{i + 1}", causality=Fmi2Causality.input,
                                        variability=Fmi2Variability.continuous, start=0.0,
                                        description=f"plant state x{i + 1}", getter=self._input_getter(i),
                                        setter=self._input_setter(i)))
        self.register_variable(Real("yr_in", causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                    start=0.0, description="reference y_r, used when yr_from_input is true",
                                    getter=lambda: self.yr_in, setter=self._set_yr_in))
        outputs = [("v", "control command v (eq. 69)"),
                   ("yr", "reference y_r(t)"),
                   ("e1", "tracking error e1 = x1 - y_r"),
                   ("zeta1", "transformed error zeta1 (eq. 14)"),
                   ("omega", "performance function omega(t) (eq. 10)"),
                   ("band_lower", "lower edge of the band for e1"),
                   ("band_upper", "upper edge of the band for e1"),
                   ("bound_ratio", "|e1| over the band edge on its side (1 at the edge)")]
        outputs += [(f"z{i}", f"backstepping error z{i} = x{i} - alpha{i - 1}") for i in range(2, n + 1)]
        # every output value is computed once per evaluation, in this order (see _evaluate)
        self._law_vrs = [len(self.vars) + i for i in range(len(outputs))]
        self._read_plans = {}
        for index, (name, description) in enumerate(outputs):
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.calculated, description=description,
                                        getter=self._output_getter(index)))
        # the norms depend on the weights only (no direct feedthrough): their own cache
        self._norm_vrs = [len(self.vars) + i for i in range(n)]
        for i in range(1, n + 1):
            self.register_variable(Real(f"theta{i}_norm", causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous, initial=Fmi2Initial.calculated,
                                        description=f"Euclidean norm of the weight estimate theta{i}",
                                        getter=self._norm_getter(i - 1)))
        outputs += [(f"theta{i}_norm", "") for i in range(1, n + 1)]
        self.register_variable(Integer("status", causality=Fmi2Causality.output, variability=Fmi2Variability.discrete,
                                       initial=Fmi2Initial.calculated, getter=self._get_status,
                                       description="0 = ok, 1 = bound violated, 2 = invalid input (NaN/inf)"))
        self._outputs = [name for name, _ in outputs] + ["status"]
        for name, unit, text in (("k", "1", "gain k{i} (> 0)"), ("r", "1", "adaptation rate r{i} (> 0)"),
                                 ("sigma", "1/s", "leakage sigma{i} (> 0) of the adaptive law")):
            for i in range(1, n + 1):
                self._parameter(Real, f"{name}{i}", unit, text.format(i=i) + ", eqs. 23-69")
        self._parameter(Integer, "m", None, "MTN order m (>= 1), eq. 6")
        for name in ("w1", "w2", "w3", "iota_c"):
            self._parameter(Real, name, *_SCALARS[name])
        self._parameter(Integer, "approximator", None, "approximator: 0 = MTN (eq. 6), 1 = Gaussian RBF")
        for i in range(1, n + 1):
            self._parameter(Integer, f"rbf_centres{i}", None, f"RBF: centres per input in network {i} (>= 2)")
        for i, var in enumerate(["zeta1"] + [f"z{j}" for j in range(2, n + 1)], start=1):
            self._parameter(Real, f"rbf_half_width{i}", "1", f"RBF: grid half-width along input {var} (> 0)")
        for name in ("yr_amplitude", "yr_frequency", "yr_phase", "yr_offset"):
            self._parameter(Real, name, *_SCALARS[name])
        self._parameter(Boolean, "yr_from_input", None, "take y_r from input yr_in instead of the internal sine")
        self._parameter(Integer, "band", None, "band: 0 = symmetric (-omega/2, omega/2), 1 = asymmetric (eqs. 11-12)")
        for name in ("delta", "violation_fraction"):
            self._parameter(Real, name, *_SCALARS[name])

    def _parameter(self, cls, name, unit, description):
        kwargs = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed, description=description,
                      getter=lambda: self.params[name], setter=lambda value: self.params.__setitem__(name, value))
        self.register_variable(cls(name, unit=unit, **kwargs) if unit else cls(name, **kwargs))

    def _input_getter(self, i):
        return lambda: self.x[i]

    def _input_setter(self, i):
        def setter(value):
            self.x[i] = value
            self._out = None
        return setter

    def _set_yr_in(self, value):
        self.yr_in = value
        self._out = None

    def _output_getter(self, index):
        def getter():
            if self._out is None or self._out_time != self.time:
                self._evaluate()
            return self._values[index]
        return getter

    def _norm_getter(self, i):
        def getter():
            if self._norms is None:
                self._norms = self.ctrl.theta_norms()
            return self._norms[i]
        return getter

    def _get_status(self):
        if self._out is None or self._out_time != self.time:
            self._evaluate()
        return self.status

    def get_real(self, vrs):
        # fast path for a batch of law outputs (the master's read after setting x): one staleness
        # check, then the evaluated values by index; anything else goes through the getters
        key = tuple(vrs)
        plan = self._read_plans.get(key)
        if plan is None:
            index = {self.vars[vr].value_reference: i for i, vr in enumerate(self._law_vrs + self._norm_vrs)}
            plan = self._read_plans[key] = [index[vr] for vr in key] if all(vr in index for vr in key) and any(
                vr in self._law_vrs for vr in key) else False     # norms alone: no evaluation
        if plan is False:
            return _support.get_real(self, vrs)
        if self._out is None or self._out_time != self.time:
            self._evaluate()
        values = self._values
        if max(plan) >= len(values):                # law outputs and weight norms in one read
            values = values + [self._norm_getter(i)() for i in range(self.order)]
        return [float(values[i]) for i in plan]

    def set_real(self, vrs, values):
        _support.set_real(self, vrs, values)

    def to_xml(self, model_options=dict()):
        inputs = [f"x{i}" for i in range(1, self.order + 1)] + ["yr_in"]
        deps = {name: inputs for name in self._outputs if not name.endswith("_norm")}
        deps.update({name: [] for name in self._outputs if name.endswith("_norm")})
        return _support.finish_model_description(super().to_xml(model_options), self.vars.values(), deps)

    # -- model ------------------------------------------------------------------------------
    @reporting
    def _evaluate(self):
        """The law at (current time, current inputs), computed once per change."""
        if self._out is not None and self._out_time == self.time:
            return self._out
        t = self.time
        yr = self.yr_in if self.params["yr_from_input"] else None
        bad = None
        if not math.isfinite(sum(self.x) + (0.0 if yr is None else yr)):   # a NaN or inf somewhere: find it
            names = [f"x{i}" for i in range(1, self.order + 1)] + (["yr_in"] if yr is not None else [])
            bad = _support.first_non_finite(names, self.x + ([yr] if yr is not None else []))
        self.status, self._failure = STATUS_OK, None
        if bad is not None:
            ref = self.ctrl.law.ref(t) if yr is None else yr
            out = self._held(t, ref, self.x[0] - ref, float("nan"))
            self._record_failure(STATUS_INVALID_INPUT, f"input {bad[0]} = {bad[1]} is not finite at t = {t:.9g} s")
        else:
            try:
                out = self.ctrl.output(t, self.x, yr)
            except _core.BoundViolation as exc:
                out = self._held(t, self.x[0] - exc.e1, exc.e1, exc.ratio)
                self._record_failure(STATUS_BOUND_VIOLATED, f"{exc} (x = {self.x})")
            else:
                if math.isfinite(out.v):
                    self._valid = out
                else:
                    out = self._held(t, out.yr, out.e1, out.ratio)
                    self._record_failure(STATUS_INVALID_INPUT, f"control command v became non-finite at "
                                                               f"t = {t:.9g} s (x = {self.x})")
        self._out, self._out_time = out, t
        band = self.ctrl.band
        self._values = [out.v, out.yr, out.e1, out.zeta1, out.omega, band.lo * out.omega, band.hi * out.omega,
                        out.ratio, *out.z[1:]]      # the order of the outputs registered in _register
        return out

    def _held(self, t, yr, e1, ratio):
        """Outputs at a failed sample: the true e1 and funnel, the last valid v, zeta1 and z."""
        last = self._valid
        omega = self.ctrl.law.perf.omega(t)
        n = self.order
        return _core.LawOutput(v=last.v if last else 0.0, yr=yr, e1=e1, zeta1=last.zeta1 if last else 0.0, omega=omega,
                               z=list(last.z) if last else [0.0] * n, alpha=list(last.alpha) if last else [],
                               g=None, ratio=ratio)

    def _record_failure(self, status, message):
        self.status, self._failure = status, message
        _support.log_error(self, f"{message}")

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)
        self._out = None

    @reporting
    def exit_initialization_mode(self):
        try:
            params = self._controller_parameters()
            yr0 = self.yr_in if self.params["yr_from_input"] else None
            self.ctrl = _core.SampledController(params, self.time, self.x[0], yr0)
        except ValueError as exc:
            _support.fail(self, f"initialization refused: {exc}")
        self._out = self._norms = None
        self.initialized = True

    @step_reporting
    def do_step(self, current_time, step_size):
        # the FMU's own clock (last point + h) and the importer's t_k may differ by rounding:
        # within 1e-9 h they are the same communication point and the evaluation is reused
        if abs(self.time - current_time) > 1e-9 * step_size:
            self.time = float(current_time)
            self._out = None
        self._evaluate()
        if self._failure is not None:
            return False   # logged when detected; the weights stay as they were
        self.ctrl.advance(step_size)
        self._norms = None
        self.time = current_time + step_size
        self._out = None
        return True

    # -- FMU state --------------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"params": dict(self.params), "x": list(self.x), "yr_in": self.yr_in, "time": self.time,
                "initialized": self.initialized, "controller": self.ctrl.get_state(),
                "last_valid": None if self._valid is None else [self._valid.v, self._valid.zeta1,
                                                                list(self._valid.z), list(self._valid.alpha)]}

    @reporting
    def _set_fmu_state(self, state):
        self.params = dict(state["params"])
        self.x, self.yr_in = list(state["x"]), state["yr_in"]
        self.time, self.initialized = state["time"], state["initialized"]
        params = self._controller_parameters()
        if params != self.ctrl.params:   # a fresh instance: rebuilt from the state, no start-up checks
            self.ctrl = _core.SampledController.restored(params, state["controller"])
        else:
            self.ctrl.set_state(state["controller"])
        last = state.get("last_valid")
        self._valid = None if last is None else _core.LawOutput(last[0], 0.0, 0.0, last[1], 0.0, last[2], last[3],
                                                                None, 0.0)
        self._out = self._norms = None

