"""The MTN-PPTC law of one configuration as a form (straight-line code), built once from the generic law.

:meth:`pptc.controller.law.PPTCLaw.evaluate` loops over the n networks, builds each MTN basis
P_m(s^(i)) (eq. 6) as a list and takes ``sum(map(mul, theta, P))``; per communication point
that bookkeeping costs more than the arithmetic. For one configuration (order n, MTN order m)
:func:`law_form` writes the same computation as a :class:`~pptc.controller.codeform.Form`
without loops, which each target prints: the scalar code here (:func:`compile_law`, what the
controller FMU runs), and in the batch engine the numpy array path and the compiled kernel.

- every monomial of eq. 6 is computed once for all networks, by the same parent-times-variable
  chain as :class:`pptc.controller.basis.MTNBasis` (a monomial's parent does not depend on the
  network's dimension, so the values are the same floats);
- each ``theta^T P`` is written ``0.0 + t0*p0 + t1*p1 + ...``, which is what ``sum`` computes
  (it starts from the integer 0 and adds left to right);
- every other expression is the generic one, operand for operand (eqs. 10, 14, 20, 23-69).

So the results are bit-identical to the generic law (``tests/test_lawgen.py`` checks random
states, weights, references, both bands and the bound violation). The generic law stays the
definition: it is what the continuous-time oracle differentiates by complex step, and what the
RBF approximator uses in the FMU. The constants the law binds, and where each comes from, are one
table, :data:`LAW_CONSTANTS`. :func:`compile_theta_step` unrolls the exact theta update of
docs/equations.md, section 6.
"""

from __future__ import annotations

import functools
import itertools
import math

from .codeform import Form, Guard, Let, expr, scalar_source
from .errors import BoundViolation
from .law import LawOutput, PPTCLaw

__all__ = ["LAW_CONSTANTS", "law_constants", "law_constant_values", "law_form", "law_source", "compile_law",
           "theta_step_source", "compile_theta_step"]

LAW_CONSTANTS = (
    ("w1", "w1", "time"), ("w2", "w2", "time"), ("w3", "w3", "time"),
    ("amp", "yr_amplitude", "time"), ("freq", "yr_frequency", "time"), ("phase", "yr_phase", "time"),
    ("offset", "yr_offset", "time"),
    ("lo", "lo", "band"), ("hi", "hi", "band"), ("a", "a", "band"), ("b", "b", "band"),
    ("vf", "violation_fraction", "law"), ("k", "k", "gains"), ("r", "r", "gains"), ("iota_c", "iota_c", "law"),
    ("gn", "g", "gains"),
)
"""The law's constants in the order the generated ``_make`` binds them: (name in the law, the
parameter or band attribute it is, group). ``k``, ``r`` and the known input gains ``gn`` are
vectors of n entries (``k0``.., the parameters ``k1``..``kn``; ``gn0``.., the parameters ``g1``..``gn``). The group ``time`` (funnel and internal reference) is what makes
omega(t) and y_r(t) the same for every point of a batch that shares it."""


ACTUATOR_CONSTANTS = (("cv_min", "v_min", "law"), ("cv_max", "v_max", "law"), ("cv_rate", "v_rate_max", "law"))
"""The constants the law that knows the actuator adds (docs/equations.md, section 10): the limits the
controller applies to its own command (the scalar controller applies them outside the law,
:mod:`pptc.controller.actuator`; the batch kernel inside)."""


def law_constants(n: int, compensated: bool = False) -> list[tuple[str, str, str]]:
    """:data:`LAW_CONSTANTS` for order n, vectors expanded: ``(name, column, group)`` with the column
    the parameter's name (``k1``..``kn`` for ``k0``..``k{n-1}``); ``compensated``: then
    :data:`ACTUATOR_CONSTANTS`."""
    out = []
    for name, column, group in LAW_CONSTANTS:
        if column in ("k", "r", "g"):
            out += [(f"{name}{i}", f"{column}{i + 1}", group) for i in range(n)]
        else:
            out.append((name, column, group))
    return out + (list(ACTUATOR_CONSTANTS) if compensated else [])


def law_constant_values(params, band) -> list[float]:
    """The values of :func:`law_constants` for ``params`` (:class:`ControllerParameters`) and ``band``."""
    out = []
    for _, column, group in law_constants(params.order, params.limits_known):
        if group == "band":
            out.append(getattr(band, column))
        elif column[0] in "krg" and column[1:].isdigit():
            out.append(getattr(params, column[0])[int(column[1:]) - 1])
        else:
            out.append(getattr(params, column))
    return out


def _basis_combos(d: int, m: int):
    """The combos of network with ``d`` inputs, in :class:`MTNBasis` order (degree, then lexicographic)."""
    return [c for degree in range(1, m + 1) for c in itertools.combinations_with_replacement(range(d), degree)]


@functools.lru_cache(maxsize=None)
def law_form(n: int, m: int, rbf_sizes: tuple | None = None, compensated: bool = False, cross: bool = False,
             rbf_grids: tuple | None = None) -> Form:
    """The law of order n, MTN order m as a form: ``evaluate(t, x, thetas, yr=None)``.

    ``compensated``: the law that knows the actuator (docs/equations.md, section 10),
    ``evaluate(t, x, thetas, xi, yr=None)`` with xi the auxiliary states xi_2..xi_n, z_i the
    compensated x_i - alpha_{i-1} - xi_i and v the command before the limits. ``cross``: with the cross
    term of the step before in alpha_2..alpha_{n-1} and v (``cross_terms``, section 9).

    With ``rbf_grids`` (per network: the centres per input and the half-widths), the law of the RBF
    approximator with its basis written out (:func:`_rbf_basis`: what :class:`RBFBasis` computes, the same
    operations in the same order, for the compiled batch kernels).

    With ``rbf_sizes`` (the number of RBFs of each network), the law of the RBF approximator: network
    i's basis is the constant ``basis<i>`` called with ``[zeta1, z2, .., z_i]`` (only the numpy array
    target prints it), the rest as for the MTN (``sum(map(mul, theta, P))`` is the same left-to-right
    sum from 0). Built once per process and configuration (the same object each call).
    """
    L: list = []
    L += [Let("ex", expr("exp(-w3 * t)")), Let("omega", expr("w1 * ex + w2")),
          Let("yr", expr("amp * sin(freq * t + phase) + offset"), default=True),
          Let("e1", expr("x0 - yr")),
          Let("ratio", expr("e1 / (hi * omega) if e1 >= 0.0 else e1 / (lo * omega)")),
          Guard("BoundViolation", expr("ratio >= vf"),
                tuple(expr(r) for r in ("float(t)", "float(e1)", "hi * omega if e1 >= 0 else lo * omega", "ratio",
                                        "vf"))),
          Let("arg", expr("(e1 / omega - b) / a")), Let("c", expr("cos(arg)")), Let("zeta1", expr("tan(arg)")),
          Let("ybar", expr("1.0 / (a * omega * c * c)"))]
    s_names = ["zeta1"] + [f"z{j}" for j in range(1, n)]
    monomials: dict = {}
    weights, regressors = [], []
    for i in range(n):
        if i > 0:
            L.append(Let(f"z{i}", expr(f"x{i} - alpha{i} - xi{i}" if compensated else f"x{i} - alpha{i}")))
        if rbf_grids is not None:
            basis = _rbf_basis(i, rbf_grids[i], s_names, L)
        elif rbf_sizes is None:
            basis = _monomials(i, m, s_names, monomials, L)
        else:
            basis = [f"q{i}_{j}" for j in range(rbf_sizes[i])]
            L.append(Let(tuple(basis), expr(f"basis{i}([{', '.join(s_names[:i + 1])}])")))
        names = [f"a{i}_{j}" for j in range(len(basis))]
        weights.append(tuple(names))
        L.append(Let(f"dot{i}", expr("0.0 + " + " + ".join(f"{w} * {q}" for w, q in zip(names, basis)))))
        L.append(Let(f"cg{i}", expr(f"r{i} * {s_names[i]}")))
        regressors.append(tuple(expr(f"cg{i} * {q}") for q in basis))
        L += _alpha(i, n, cross)
    constants = tuple((name, group) for name, _, group in law_constants(n, compensated))
    if rbf_sizes is not None:
        constants += tuple((f"basis{i}", "bases") for i in range(n))
    outputs = [("v", expr("v")), ("yr", expr("yr")), ("e1", expr("e1")), ("zeta1", expr("zeta1")),
               ("omega", expr("omega")), ("z", tuple(expr(z) for z in ["e1"] + s_names[1:])),
               ("alpha", tuple(expr(f"alpha{i}") for i in range(1, n))), ("g", tuple(regressors)),
               ("ratio", expr("ratio"))]
    inputs: tuple = (("t", None), ("x", tuple(f"x{i}" for i in range(n))), ("thetas", tuple(weights)))
    if compensated:
        inputs += (("xi", tuple(f"xi{i}" for i in range(1, n))),)
    return Form("evaluate", constants, inputs, tuple(L), tuple(outputs), result="_LawOutput")


def _monomials(i: int, m: int, s_names, monomials: dict, L: list) -> list[str]:
    """The names of network i's monomials (eq. 6), adding to ``L`` those no network computed yet."""
    out = []
    for combo in _basis_combos(i + 1, m):
        if combo not in monomials:
            name = monomials[combo] = f"m{len(monomials)}"
            parent = s_names[combo[0]] if len(combo) == 1 else f"{monomials[combo[:-1]]} * {s_names[combo[-1]]}"
            L.append(Let(name, expr(parent)))
        out.append(monomials[combo])
    return out


def _rbf_basis(i: int, grid, s_names, L: list) -> list[str]:
    """Network i's Gaussian basis written out, as :meth:`RBFBasis.__call__` computes it: per input d,
    u = (s_d - c) / b and exp(-(u * u)) at each centre c (``numpy.linspace``'s values, b the spacing),
    then the product over the inputs in ``itertools.product`` order (the last input fastest), each
    product formed left to right as ``numpy.multiply.outer`` does."""
    import numpy as np

    counts, half_widths = grid
    current: list[str] = []
    for d, (count, half) in enumerate(zip(counts, half_widths)):
        width = 2.0 * float(half) / (int(count) - 1)
        gaussians = []
        for j, centre in enumerate(np.linspace(-float(half), float(half), int(count)).tolist()):
            u, g = f"u{i}_{d}_{j}", f"e{i}_{d}_{j}"
            L += [Let(u, expr(f"({s_names[d]} - ({centre!r})) / {width!r}")), Let(g, expr(f"exp(-({u} * {u}))"))]
            gaussians.append(g)
        if d == 0:
            current = gaussians
            continue
        products: list[str] = []
        for a in current:
            for b in gaussians:
                name = f"p{i}_{d}_{len(products)}"
                L.append(Let(name, expr(f"{a} * {b}")))
                products.append(name)
        current = products
    return current


def _alpha(i: int, n: int, cross: bool = False) -> list:
    """alpha_{i+1} (eqs. 23-61), or v for the last network (eq. 69), from ``dot<i>`` = theta_i^T P(s_i);
    ``cross``: minus the step before's cross term, g_1 Ybar zeta1 or g_{i-1} z_{i-1} (section 9)."""
    if i == 0:
        # omega' = -w1 w3 exp(-w3 t) (eq. 10): the same exp as omega's, computed once
        alpha = Let("alpha1", expr("(-(k0 * zeta1 + dot0) / ybar + (-w1 * w3 * ex / omega) * e1) / gn0"))
        return [alpha]
    before = "" if not cross else f" - gn{i - 1} * (ybar * zeta1)" if i == 1 else f" - gn{i - 1} * z{i - 1}"
    if i < n - 1:
        return [Let(f"alpha{i + 1}", expr(f"(-k{i} * z{i} - dot{i}{before}) / gn{i}"))]
    return [Let("u", expr(f"-k{i} * z{i} - dot{i}{before}")), Let("v", expr(f"u / (iota_c * gn{i})"))]


def law_source(n: int, m: int) -> str:
    """The scalar Python source of :func:`law_form` (what the controller FMU compiles)."""
    return scalar_source(law_form(n, m))


def compile_law(law: PPTCLaw):
    """``evaluate(t, x, thetas, yr=None) -> LawOutput``: :meth:`PPTCLaw.evaluate` (real arguments,
    ``check=True``) as straight-line code, or None when the law uses the RBF approximator.

    Raises :class:`~pptc.controller.errors.BoundViolation` exactly where the generic law does.
    """
    p = law.params
    if p.approximator != "mtn":
        return None
    return _law_factory(p.order, p.m, p.limits_known, p.cross_terms)(*law_constant_values(p, law.band))


SCALAR_FUNCTIONS = {"_f_exp": math.exp, "_f_sin": math.sin, "_f_cos": math.cos, "_f_tan": math.tan,
                    "_f_float": float}
"""The functions the scalar law calls, by their names in the printed source."""


@functools.lru_cache(maxsize=None)
def _law_factory(n: int, m: int, compensated: bool = False, cross: bool = False):
    """The compiled ``_make`` for order n and MTN order m (compiled once per process)."""
    namespace = {"__builtins__": {}, **SCALAR_FUNCTIONS, "_LawOutput": LawOutput, "_BoundViolation": BoundViolation}
    source = scalar_source(law_form(n, m, None, compensated, cross))
    exec(compile(source, f"<law n={n} m={m}>", "exec"), namespace)  # noqa: S102 - our own source
    return namespace["_make"]


def theta_step_source(sizes) -> str:
    """Python source of ``step(thetas, g, E, F) -> new thetas``: theta_i <- E_i theta_i + F_i g_i."""
    n = len(sizes)
    lines = ["def step(thetas, g, E, F):",
             f"    {', '.join(f'E{i}' for i in range(n))}, = E",
             f"    {', '.join(f'F{i}' for i in range(n))}, = F",
             f"    {', '.join(f'th{i}' for i in range(n))}, = thetas",
             f"    {', '.join(f'g{i}' for i in range(n))}, = g"]
    rows = []
    for i, size in enumerate(sizes):
        lines.append(f"    {', '.join(f't{i}_{j}' for j in range(size))}, = th{i}")
        lines.append(f"    {', '.join(f'q{i}_{j}' for j in range(size))}, = g{i}")
        rows.append("[" + ", ".join(f"E{i} * t{i}_{j} + F{i} * q{i}_{j}" for j in range(size)) + "]")
    lines.append(f"    return [{', '.join(rows)}]")
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=None)
def _step_factory(sizes: tuple):
    namespace: dict = {"__builtins__": {}}
    exec(compile(theta_step_source(list(sizes)), "<theta step>", "exec"), namespace)  # noqa: S102 - our own source
    return namespace["step"]


def compile_theta_step(sizes):
    """``step(thetas, g, E, F)``: the exact theta update of :meth:`PPTCLaw.theta_step` for weight vectors
    of ``sizes``, unrolled (E, F from :meth:`PPTCLaw.step_coefficients`)."""
    return _step_factory(tuple(sizes))
