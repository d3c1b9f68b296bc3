"""The controller's parameters as one flat table of named values, as the controller FMU names them.

``k1..kn``, ``r1..rn``, ``sigma1..sigman``, ``g1..gn`` (known input gains), ``limits_known``, ``cross_terms``, ``v_min``, ``v_max``, ``v_rate_max``, ``m``, ``w1``, ``w2``, ``w3``, ``iota_c``,
``approximator`` (0 = MTN, 1 = RBF), ``rbf_centres1..n``, ``rbf_half_width1..n``,
``yr_amplitude``, ``yr_frequency``, ``yr_phase``, ``yr_offset``, ``yr_from_input``, ``band``
(0 = symmetric, 1 = asymmetric), ``delta``, ``violation_fraction``. The controller FMU
(``fmus/controller_fmu.py``) and a batch of study points (:mod:`pptc.batch.law_arrays`) read the
same table into :class:`~pptc.controller.parameters.ControllerParameters` here, so a point run in
a batch gets the controller the FMU would build.
"""

from __future__ import annotations

from .parameters import APPROXIMATORS, BANDS, ControllerParameters

__all__ = ["SCALAR_SETTINGS", "controller_settings", "parameters_from_settings"]

SCALAR_SETTINGS = ("w1", "w2", "w3", "iota_c", "yr_amplitude", "yr_frequency", "yr_phase", "yr_offset", "delta",
                   "violation_fraction", "v_min", "v_max", "v_rate_max")
"""The settings that are one number each and a field of :class:`ControllerParameters` of that name."""


def controller_settings(p: ControllerParameters) -> dict:
    """The flat table (module docstring) of the parameters ``p``; ``yr_from_input`` false."""
    d = {}
    for name in ("k", "r", "sigma", "g"):
        d.update({f"{name}{i}": v for i, v in enumerate(getattr(p, name), start=1)})
    d.update({name: getattr(p, name) for name in SCALAR_SETTINGS})
    d.update({f"rbf_centres{i}": c for i, c in enumerate(p.rbf_centres, start=1)})
    d.update({f"rbf_half_width{i}": w for i, w in enumerate(p.rbf_half_widths, start=1)})
    d.update({"m": p.m, "approximator": APPROXIMATORS.index(p.approximator), "band": BANDS.index(p.band),
              "yr_from_input": False, "limits_known": p.limits_known,
              "cross_terms": p.cross_terms})
    return d


def parameters_from_settings(d: dict, n: int) -> ControllerParameters:
    """The :class:`ControllerParameters` of order ``n`` that the flat table ``d`` sets.

    Raises
    ------
    ValueError
        A value out of range, naming the parameter.
    """
    for name, choices in (("approximator", APPROXIMATORS), ("band", BANDS)):
        if d[name] not in range(len(choices)):
            options = ", ".join(f"{i} = {c}" for i, c in enumerate(choices))
            raise ValueError(f"parameter {name} must be one of {options}; got {d[name]}")
    seq = lambda name: tuple(d[f"{name}{i}"] for i in range(1, n + 1))  # noqa: E731
    return ControllerParameters(
        k=seq("k"), r=seq("r"), sigma=seq("sigma"), g=seq("g"), m=d["m"], approximator=APPROXIMATORS[d["approximator"]],
        rbf_centres=seq("rbf_centres"), rbf_half_widths=seq("rbf_half_width"), band=BANDS[d["band"]],
        limits_known=bool(d.get("limits_known", False)), cross_terms=bool(d.get("cross_terms", False)),
        **{name: d[name] for name in SCALAR_SETTINGS})
