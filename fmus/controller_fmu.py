"""Controller FMU: the MTN-PPTC controller of order n (docs/equations.md, sections 3-6, 8).

Thin adapter over :class:`pptc.controller.SampledController` and
:class:`pptc.controller.evaluation.Evaluator`; no mathematics here and no FMI version: its interface
(:meth:`ControllerAdapter.interface`) is registered by the FMI 2.0 layer (:mod:`pptc.fmus.fmi2_script`) or
the FMI 3.0 layer (:mod:`pptc.fmus.fmi3_script`).

Variables (value references in this order, stable across builds):

- inputs ``x1``..``xn`` (plant state), ``yr_in`` (reference, used only when
  ``yr_from_input`` is true);
- outputs ``v`` (control command), ``yr``, ``e1``, ``zeta1``, ``omega``,
  ``band_lower``, ``band_upper``, ``bound_ratio`` (|e1| over the band edge),
  ``z2``..``zn``, ``theta1_norm``..``thetan_norm``, ``status`` (Integer:
  0 = ok, 1 = bound violated, 2 = invalid input), ``error_message`` (String, the last variable: why it
  failed, as logged; "" while all is well);
- parameters ``k1..kn``, ``r1..rn``, ``sigma1..sigman``, ``m``, ``w1``, ``w2``,
  ``w3``, ``iota_c``, ``approximator`` (0 = MTN, 1 = RBF), ``rbf_centres1..n``,
  ``rbf_half_width1..n``, ``yr_amplitude``, ``yr_frequency``, ``yr_phase``,
  ``yr_offset``, ``yr_from_input``, ``band`` (0 = symmetric, 1 = asymmetric),
  ``delta``, ``violation_fraction``, ``limits_known``, ``v_min``, ``v_max``, ``v_rate_max`` (the
  actuator's limits the controller compensates when ``limits_known``), ``cross_terms`` (backstepping's
  cross terms, off by default: docs/equations.md, section 9), ``g1..gn`` (the plant's
  known input gains, 1 by default: the paper's law).

Every output is direct feedthrough of the inputs at the same communication
point: after the inputs are set, reading ``v`` evaluates the law at the current
time with the current weights. ``do_step(t, h)`` advances the weights over the
step with the regressors of that evaluation held (exact update), re-evaluating
first if the inputs or the time changed since.

Failures (see ``fmus/core.py`` for why):

- an invalid parameter or e1(0) outside the band is logged, naming the
  parameter, and fails ``fmi2ExitInitializationMode`` (fmi2Error, fmi3Error);
- a NaN or infinite input, or a bound violation (|e1| at ``violation_fraction``
  of the band edge), is logged with the time and the values when the outputs
  are evaluated; ``status`` becomes 1 or 2, ``e1``, ``yr``, ``omega``, the band
  edges and ``bound_ratio`` show the offending sample, ``v``, ``zeta1`` and
  ``z_i`` hold their last valid values (tan() is never evaluated past the
  edge), and ``do_step`` is discarded (fmi2Discard, fmi3Discard) without
  touching the weights;
- ``error_message`` holds each reason logged (``fmus/core.py``: which one); reading it
  evaluates at the current inputs first, as reading ``status`` does.

FMU state: parameters, inputs, time and the controller state (all weights, the
held regressors, the band); serialized as JSON (exact for floats).
"""

import dataclasses
import importlib
import json
from pathlib import Path

# in an FMU, its variant file names the (renamed) modules this adapter wraps: read at import time, before
# they are imported; imported as pptc.fmus.controller_fmu (in-process, in tests) it wraps the package's own
# (fmus.core.wrapped)
_BUILT = None if __package__ else json.loads(Path(__file__).with_name("pptc_variant.json").read_text("utf-8"))
_fmu = importlib.import_module(_BUILT["fmucore"] if _BUILT else f"{__package__}.core")
_VARIANT, _core = _fmu.wrapped(_BUILT, __package__, fmu="PptcControllerN3", order=3, core="controller")
_evaluation = importlib.import_module(_VARIANT["core"] + ".evaluation")
Variable, reporting, step_reporting = _fmu.Variable, _fmu.reporting, _fmu.step_reporting
STATUS_OK = _evaluation.STATUS_OK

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


_OUTPUT_UNIT_OF = {"v": "v", "yr": "x1", "e1": "x1", "omega": "x1", "band_lower": "x1", "band_upper": "x1"}
"""Outputs whose unit is a plant variable's (a controller built for a plant, ``units``): v that of v,
the reference, e1 and the funnel that of x1; z_i that of x_i."""


def _unit_of(name: str, units: dict):
    """The unit of controller variable ``name`` from the plant's ``units`` (None: the default)."""
    if name in _OUTPUT_UNIT_OF:
        return units.get(_OUTPUT_UNIT_OF[name])
    if name == "yr_in":
        return units.get("x1")
    if name[0] in "xz" and name[1:].isdigit():
        return units.get(f"x{name[1:]}")
    if name in ("v_min", "v_max"):
        return units.get("v")
    if name == "v_rate_max" and units.get("v"):
        return f"{units['v']}/s"
    return None


def controller_interface(n: int, units: dict | None = None):
    """The controller FMU's variables of order ``n``, in value-reference order; ``units``: the plant's
    (``{"x1": "rad", "v": "V", ...}``), for a controller built for a plant (:func:`_unit_of`)."""
    interface = _interface(n)
    if not units:
        return interface
    variables = tuple(dataclasses.replace(v, unit=_unit_of(v.name, units) or v.unit) for v in interface.variables)
    extra = tuple(sorted({v.unit for v in variables if v.unit} - {v.unit for v in interface.variables}))
    return _fmu.Interface(variables, extra_units=extra)


def _interface(n: int):
    inputs = tuple(f"x{i}" for i in range(1, n + 1)) + ("yr_in",)
    out = dict(causality="output", variability="continuous", type="Real", initial="calculated")
    par = lambda name, type_, unit, text: Variable(name, "parameter", "fixed", type_, text, unit=unit)  # noqa: E731
    v = [Variable(f"x{i}", "input", "continuous", "Real", f"plant state x{i}", start=0.0) for i in range(1, n + 1)]
    v.append(Variable("yr_in", "input", "continuous", "Real", "reference y_r, used when yr_from_input is true",
                      start=0.0))
    v += [Variable(name, description=text, depends_on=inputs, **out) for name, text in _evaluation.output_names(n)]
    # the norms depend on the weights only (no direct feedthrough)
    v += [Variable(f"theta{i}_norm", description=f"Euclidean norm of the weight estimate theta{i}", depends_on=(),
                   **out) for i in range(1, n + 1)]
    v.append(Variable("status", "output", "discrete", "Integer", "0 = ok, 1 = bound violated, 2 = invalid input "
                      "(NaN/inf)", initial="calculated", depends_on=inputs))
    for name, unit, text in (("k", "1", "gain k{i} (> 0)"), ("r", "1", "adaptation rate r{i} (> 0)"),
                             ("sigma", "1/s", "leakage sigma{i} (> 0) of the adaptive law")):
        v += [par(f"{name}{i}", "Real", unit, text.format(i=i) + ", eqs. 23-69") for i in range(1, n + 1)]
    v.append(par("m", "Integer", None, "MTN order m (>= 1), eq. 6"))
    v += [par(name, "Real", *_SCALARS[name]) for name in ("w1", "w2", "w3", "iota_c")]
    v.append(par("approximator", "Integer", None, "approximator: 0 = MTN (eq. 6), 1 = Gaussian RBF"))
    v += [par(f"rbf_centres{i}", "Integer", None, f"RBF: centres per input in network {i} (>= 2)")
          for i in range(1, n + 1)]
    v += [par(f"rbf_half_width{i}", "Real", "1", f"RBF: grid half-width along input {var} (> 0)")
          for i, var in enumerate(["zeta1"] + [f"z{j}" for j in range(2, n + 1)], start=1)]
    v += [par(name, "Real", *_SCALARS[name]) for name in ("yr_amplitude", "yr_frequency", "yr_phase", "yr_offset")]
    v.append(par("yr_from_input", "Boolean", None, "take y_r from input yr_in instead of the internal sine"))
    v.append(par("band", "Integer", None, "band: 0 = symmetric (-omega/2, omega/2), 1 = asymmetric (eqs. 11-12)"))
    v += [par(name, "Real", *_SCALARS[name]) for name in ("delta", "violation_fraction")]
    v.append(par("limits_known", "Boolean", None, "the controller knows the actuator's limits and compensates "
                 "them (false: the paper's law)"))
    v += [par(name, "Real", None, text) for name, text in (
        ("v_min", "actuator range: lowest v (used when limits_known)"),
        ("v_max", "actuator range: highest v (> v_min; used when limits_known)"),
        ("v_rate_max", "actuator's largest |dv/dt| per second (0: no rate limit; used when limits_known)"))]
    v += [par(f"g{i}", "Real", None, f"known input gain g{i} of the plant (non-zero; 1 = the paper's law): "
              f"{'v' if i == n else f'alpha{i}'} is divided by it") for i in range(1, n + 1)]
    v.append(par("cross_terms", "Boolean", None, "add backstepping's cross term of the step before to alpha2.. and "
                 "v (false: the paper's law, which has none)"))
    v.append(_fmu.error_message_variable(depends_on=inputs))   # set when an evaluation fails, as status
    return _fmu.Interface(tuple(v))


class ControllerAdapter(_fmu.Adapter):       # type: ignore[name-defined]  # the core module is loaded by name
    """The controller FMU without its FMI layer (a mixin before ``Fmi2Layer``/``Fmi3Layer``)."""

    def __init__(self, **kwargs):
        variant = {**_VARIANT, **kwargs.pop("variant", {})}
        super().__init__(**kwargs)
        self.modelName = variant["fmu"]
        n = self.order = int(variant["order"])
        self.description = (f"MTN prescribed-performance adaptive backstepping controller, order n = {n}, for "
                            f"strict-feedback plants with backlash-like hysteresis "
                            f"({'defaults: the values of a scenario' if 'defaults' in variant else 'generic defaults'})")
        base = _core.generic_parameters(n)
        self.params = {**self._params_from(base), **variant.get("defaults", {})}   # pptc.fmubuild.defaults
        self.x = [0.0] * n
        self.yr_in = 0.0
        self.time = 0.0
        self.ctrl = _core.SampledController(base)
        self.evaluator = _evaluation.Evaluator(self.ctrl)
        self._ev = None     # Evaluation at (time, inputs); None when the inputs or the time changed
        self._norms = None  # theta norms, None when the weights changed
        interface = controller_interface(n, variant.get("units"))
        self.register_interface(interface, self.accessors(interface))
        self.bind_accessors()
        names = _evaluation.output_names(n)
        self._law_vrs = {interface.value_reference(name): i for i, (name, _) in enumerate(names)}
        # the weight norms may come in the same read, after the law outputs (index len(names) + i)
        self._norm_vrs = {interface.value_reference(f"theta{i + 1}_norm"): len(names) + i for i in range(n)}
        self._input_vrs = tuple(interface.value_reference(f"x{i}") for i in range(1, n + 1))
        self._status_vr = interface.value_reference("status")

    @staticmethod
    def _params_from(p):
        return _core.controller_settings(p)

    def _controller_parameters(self):
        return _core.parameters_from_settings(self.params, self.order)

    # -- variables: name -> (getter, setter) ------------------------------------------------
    def accessors(self, interface):
        acc = {f"x{i + 1}": (self._input_getter(i), self._input_setter(i)) for i in range(self.order)}
        acc["yr_in"] = (lambda: self.yr_in, self._set_yr_in)
        acc.update({name: (self._output_getter(i), None) for i, (name, _) in enumerate(_evaluation.output_names(self.order))})
        acc.update({f"theta{i + 1}_norm": (self._norm_getter(i), None) for i in range(self.order)})
        acc["status"] = (lambda: self._current().status, None)
        acc[_fmu.ERROR_MESSAGE] = (self._evaluated_error_message, None)
        acc.update({name: self.parameter_accessors(name) for name in interface.names("parameter")})
        return acc

    def _evaluated_error_message(self):
        """``error_message`` after the evaluation at the current inputs (as ``status``)."""
        self._current()
        return self._get_error_message()

    def _input_getter(self, i):
        return lambda: self.x[i]

    def _input_setter(self, i):
        def setter(value):
            self.x[i] = value
            self._ev = None
        return setter

    def _set_yr_in(self, value):
        self.yr_in = value
        self._ev = None

    def _output_getter(self, index):
        return lambda: self._current().values[index]

    def _norm_getter(self, i):
        return lambda: self._weight_norms()[i]

    def _weight_norms(self):
        """The norms of theta_1..theta_n, computed once per change of the weights."""
        norms = self._norms
        if norms is None:
            norms = self._norms = self.ctrl.theta_norms()
        return norms

    # -- compiled requests (fmus.core.Adapter) ------------------------------------------------
    def float_reader(self, vrs):
        """A batch of law outputs (the master's read after setting x), with or without weight norms,
        is read from one evaluation (one staleness check; the values are floats already); anything
        else (norms alone: no evaluation; inputs, parameters) goes through the getters."""
        law, norms = self._law_vrs, self._norm_vrs
        if not any(vr in law for vr in vrs) or not all(vr in law or vr in norms for vr in vrs):
            return super().float_reader(vrs)
        current, weight_norms = self._current, self._weight_norms
        index = [law[vr] if vr in law else norms[vr] for vr in vrs]
        n_law = len(law)
        if index == list(range(n_law)):                    # all law outputs, in order
            return lambda: list(current().values)
        if index == list(range(n_law + len(norms))):       # and the weight norms after them
            return lambda: [*current().values, *weight_norms()]
        with_norms = max(index) >= n_law

        def read():
            values = current().values
            if with_norms:
                values = (*values, *weight_norms())
            return [values[i] for i in index]
        return read

    def integer_reader(self, vrs):
        """``status`` alone is the current evaluation's status; anything else goes through the getters."""
        if vrs == (self._status_vr,):
            current = self._current
            return lambda: [current().status]
        return super().integer_reader(vrs)

    def float_writer(self, vrs):
        """All plant states x1..xn at once (the master's write) replace the inputs in one assignment."""
        if vrs == self._input_vrs:
            def write(values):
                self.x = list(values)
                self._ev = None
            return write
        return super().float_writer(vrs)

    # -- model ------------------------------------------------------------------------------
    def _current(self):
        """The evaluation at (current time, current inputs), computed once per change."""
        ev = self._ev
        return ev if ev is not None else self._evaluate()

    @reporting
    def _evaluate(self):
        """Evaluate (or hold), and log a failure once, when it is detected."""
        ev = self._ev = self.evaluator.evaluate(self.time, self.x, self.yr_in if self.params["yr_from_input"] else None)
        if ev.failure is not None:
            self.log_error(ev.failure)
        return ev

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)
        self._ev = None

    @reporting
    def exit_initialization_mode(self):
        try:
            params = self._controller_parameters()
            yr0 = self.yr_in if self.params["yr_from_input"] else None
            self.ctrl = self.evaluator.controller = _core.SampledController(params, self.time, self.x[0], yr0)
        except ValueError as exc:
            _fmu.fail(self, f"initialization refused: {exc}")
        self._ev = self._norms = None

    @step_reporting
    def do_step(self, current_time, step_size):
        # the FMU's own clock (last point + h) and the importer's t_k may differ by rounding:
        # within 1e-9 h they are the same communication point and the evaluation is reused
        if abs(self.time - current_time) > 1e-9 * step_size:
            self.time = float(current_time)
            self._ev = None
        if self._current().failure is not None:
            return False   # logged when detected; the weights stay as they were
        self.ctrl.advance(step_size)
        self._norms = None
        self.time = current_time + step_size
        self._ev = None
        return True

    # -- FMU state --------------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"params": dict(self.params), "x": list(self.x), "yr_in": self.yr_in, "time": self.time,
                "controller": self.ctrl.get_state(),
                "last_valid": self.evaluator.get_state(), _fmu.ERROR_MESSAGE: self._get_error_message()}

    @reporting
    def _set_fmu_state(self, state):
        self.params = dict(state["params"])
        self.x, self.yr_in = list(state["x"]), state["yr_in"]
        self.time = state["time"]
        params = self._controller_parameters()
        if params != self.ctrl.params:   # a fresh instance: rebuilt from the state, no start-up checks
            self.ctrl = self.evaluator.controller = _core.SampledController.restored(params, state["controller"])
        else:
            self.ctrl.set_state(state["controller"])
        self.evaluator.set_state(state.get("last_valid"))
        self._error_message = state.get(_fmu.ERROR_MESSAGE, "")
        self._ev = self._norms = None


Adapter = ControllerAdapter
