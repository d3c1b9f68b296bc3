"""The kernel target of a form (:mod:`pptc.plant.codeform`): the FMUs' lines in a loop over points.

A kernel is the form's function body run once per point ``p`` inside ``for p in range(...)``,
with four changes and no others:

- a constant is read from its group's array, ``C[p, i]`` (:class:`Kernel.constants` says which
  array holds which group, in the form's constant order);
- a per-point input is read from its array (``x1 = X[p, 0]``, ``a0_1 = TH[p, 1]``: a nested
  input's columns side by side), and an output is written to its array (``V[p] = v``, ``G[p, j] =
  ...``); the inputs that are the same for all points stay arguments;
- a :class:`~pptc.plant.codeform.Guard` sets the point's flag; with ``skip`` the outputs already
  computed are written and the point stops there (the law's bound violation), without it the
  point goes on (the plant's loss of controllability, reported after the step);
- a function ``f`` is ``math.f`` (``abs`` the built-in), which numba compiles to libm's call,
  the same function the scalar code calls.

Statements whose values are the same for every point are computed once instead, by a second
function over the same expressions (so the same values): for the law, those of the time and the
``time`` constants alone (the funnel, the internal reference) when every point shares them
(``same``); for the plant, the calls of the time alone in each substep (``TT[j, q]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..plant.codeform import Form, Let, free_names, has_call, print_expr

__all__ = ["Kernel", "kernel_source", "shared_source", "time_calls_source", "hoisted_lets", "time_lets", "LAW_KERNEL",
           "PLANT_KERNEL"]


def _call(name: str) -> str:
    return "abs" if name == "abs" else "float" if name == "float" else f"math.{name}"


def _print(node) -> str:
    return print_expr(node, call=_call)


@dataclass(frozen=True)
class Kernel:
    """How a form becomes a kernel over points.

    Attributes
    ----------
    name : str
        The kernel's name.
    shared : tuple of str
        The form's inputs that are the same for every point: the kernel's first arguments.
    inputs : dict
        Per-point input -> the array it is read from (a sequence input: one column per name).
    outputs : dict
        Output -> the array it is written to (outputs not named are not written).
    constants : dict
        Constant group -> the array its constants are read from, columns in the form's order.
    flag : str
        The array a guard marks (cleared at each point's start).
    skip : bool
        A guard that holds stops the point (after writing the outputs already computed).
    hoist : str
        ``"time"``: top-level statements of the ``time`` constants and the shared inputs alone are
        read from ``SH`` when ``same`` (:func:`shared_source`); ``"calls"``: loop statements with a
        call of the shared inputs alone are read from ``TT[j, q]`` (:func:`time_calls_source`).
    extra : tuple of str
        Arguments before the arrays (``use_yr, yr_in, same, SH`` or ``TT``).
    """

    name: str
    shared: tuple
    inputs: dict
    outputs: dict
    constants: dict
    flag: str
    skip: bool
    hoist: str
    extra: tuple = field(default=())


LAW_KERNEL = Kernel("law", ("t",), {"x": "X", "thetas": "TH"}, {"v": "V", "e1": "E1", "ratio": "RATIO", "g": "G"},
                    {"time": "C", "band": "C", "law": "C", "gains": "C"}, "BAD", True, "time",
                    ("use_yr", "yr_in", "same", "SH"))
"""The controller's law (:func:`pptc.controller.lawgen.law_form`) over points."""

PLANT_KERNEL = Kernel("advance", ("t0", "h", "substeps"), {"x": "X", "aleph": "ALEPH"}, {"x": "X"},
                      {"parameters": "PP", "signs": "S"}, "LOST", False, "calls", ("TT",))
"""The plant's RK4 step (:func:`pptc.plant.codegen.advance_form`) over points."""


def _flat(names) -> list[str]:
    """The names of a (nested) sequence input or output, in column order."""
    if isinstance(names, tuple):
        return [leaf for item in names for leaf in _flat(item)]
    return [names]


def _columns(form: Form, spec: Kernel) -> list[str]:
    """``name = ARRAY[p, i]`` for every constant of a group the kernel reads."""
    lines, used = [], {}
    for name, group in form.constants:
        array = spec.constants[group]
        lines.append(f"{name} = {array}[p, {used.get(array, 0)}]")
        used[array] = used.get(array, 0) + 1
    return lines


def _reads(form: Form, spec: Kernel) -> list[str]:
    lines = []
    for argument, names in form.inputs:
        if argument in spec.shared:
            continue
        array = spec.inputs[argument]
        if names is None:
            lines.append(f"{argument} = {array}[p]")
        else:
            lines += [f"{name} = {array}[p, {i}]" for i, name in enumerate(_flat(names))]
    return lines


def _writes(form: Form, spec: Kernel, defined=None) -> list[str]:
    """The outputs' writes (only those whose values are already ``defined``, when given)."""
    lines = []
    for name, value in form.outputs:
        if name not in spec.outputs:
            continue
        array = spec.outputs[name]
        trees = _flat(value)
        if defined is not None and not all(free_names(tree) <= defined for tree in trees):
            continue
        if isinstance(value, tuple):
            lines += [f"{array}[p, {i}] = {_print(tree)}" for i, tree in enumerate(trees)]
        else:
            lines.append(f"{array}[p] = {_print(value)}")
    return lines


def _target_names(target) -> list[str]:
    return [target] if isinstance(target, str) else list(target)


def _shared_names(form: Form) -> set[str]:
    """The names of the ``time`` constants and the shared inputs."""
    return {name for name, group in form.constants if group == "time"} | {"t"}


def hoisted_lets(form: Form, spec: Kernel) -> list[Let]:
    """The statements a kernel reads from ``SH`` (``hoist="time"``) or ``TT`` (``hoist="calls"``), in order."""
    if spec.hoist == "time":
        known, out = _shared_names(form), []
        for s in form.statements:
            if s.kind == "let" and isinstance(s.target, str) and free_names(s.value) <= known:
                out.append(s)
                if not s.default:          # a given y_r is not shared: what follows from it is not either
                    known.add(s.target)
        return out
    return [s for s in time_lets(form, spec)[1] if has_call(s.value)]


def time_lets(form: Form, spec: Kernel) -> tuple[list, list]:
    """(top-level, loop) statements of the shared inputs alone (through the loop variable)."""
    known = set(spec.shared)
    top, inner = [], []
    for s in form.statements:
        if s.kind == "let" and free_names(s.value) <= known:
            top.append(s)
            known.update(_target_names(s.target))
        elif s.kind == "loop":
            known.add(s.var)
            for b in s.body:
                if b.kind == "let" and free_names(b.value) <= known:
                    inner.append(b)
                    known.update(_target_names(b.target))
                elif b.kind == "let":    # a name written from a point's values is no longer the time's
                    known.difference_update(_target_names(b.target))
    return top, inner


def kernel_source(form: Form, spec: Kernel) -> str:
    """The kernel ``name(<shared>, <extra>, <arrays>)`` of ``form`` over points (numba-compilable)."""
    hoisted = {id(s): q for q, s in enumerate(hoisted_lets(form, spec))}
    arrays = sorted(set(spec.inputs.values()) | set(spec.outputs.values()) | set(spec.constants.values())
                    | {spec.flag}, key=_ARGUMENT_ORDER.index)
    lines = [f"def {spec.name}({', '.join(list(spec.shared) + list(spec.extra) + arrays)}):",
             f"    for p in range({arrays[0]}.shape[0]):"]
    body = _columns(form, spec) + _reads(form, spec) + [f"{spec.flag}[p] = False"]
    defined = {name for name, _ in form.constants} | set(spec.shared) | {leaf for a, n in form.inputs for leaf in
                                                                       _flat(n if n is not None else a)}
    body += _statements(form, spec, form.statements, hoisted, defined, "")
    body += _writes(form, spec)
    return "\n".join(lines + [f"        {line}" for line in body]) + "\n"


_ARGUMENT_ORDER = ["X", "ALEPH", "TH", "C", "PP", "S", "V", "E1", "RATIO", "BAD", "G", "LOST"]


def _statements(form, spec, statements, hoisted, defined, indent) -> list[str]:
    lines = []
    for s in statements:
        if s.kind == "loop":
            lines.append(f"{indent}for {s.var} in range({s.count}):")
            defined.add(s.var)
            lines += _statements(form, spec, s.body, hoisted, defined, indent + "    ")
        elif s.kind == "guard":
            lines.append(f"{indent}if {_print(s.condition)}:")
            lines.append(f"{indent}    {spec.flag}[p] = True")
            if spec.skip:
                lines += [f"{indent}    {w}" for w in _writes(form, spec, defined)] + [f"{indent}    continue"]
        else:
            lines += _let(s, spec, hoisted.get(id(s)), indent)
            defined.update(_target_names(s.target))
    return lines


def _let(s: Let, spec: Kernel, q, indent: str) -> list[str]:
    target = s.target if isinstance(s.target, str) else f"{', '.join(s.target)},"
    computed = f"{target} = {_print(s.value)}"
    if q is None:
        if s.default:
            return [f"{indent}if use_{s.target}:", f"{indent}    {s.target} = {s.target}_in",
                    f"{indent}else:", f"{indent}    {computed}"]
        return [indent + computed]
    if spec.hoist == "calls":
        return [f"{indent}{target} = TT[j, {q}]"]
    lines = [f"{indent}if use_{s.target}:", f"{indent}    {s.target} = {s.target}_in", f"{indent}elif same:"] \
        if s.default else [f"{indent}if same:"]
    return lines + [f"{indent}    {target} = SH[{q}]", f"{indent}else:", f"{indent}    {computed}"]


def shared_source(form: Form, spec: Kernel) -> str:
    """``<name>_shared(t, C0, SH)``: the statements :func:`hoisted_lets` names, from one point's
    constants ``C0`` (a row of the ``time`` group's array), into ``SH``."""
    lines = [f"def {spec.name}_shared({', '.join(spec.shared)}, C0, SH):"]
    column = 0
    for name, group in form.constants:
        if spec.constants[group] == spec.constants["time"]:
            if group == "time":
                lines.append(f"    {name} = C0[{column}]")
            column += 1
    for q, s in enumerate(hoisted_lets(form, spec)):
        lines += [f"    {s.target} = {_print(s.value)}", f"    SH[{q}] = {s.target}"]
    return "\n".join(lines) + "\n"


def time_calls_source(form: Form, spec: Kernel) -> str:
    """``<name>_pre(<shared>, TT)``: the loop's statements of the shared inputs alone, those with a
    call stored in ``TT[j, q]`` (the same expressions, so the same values as in the step)."""
    top, inner = time_lets(form, spec)
    lines = [f"def {spec.name}_pre({', '.join(spec.shared)}, TT):"]
    lines += [f"    {s.target} = {_print(s.value)}" for s in top]
    loop = next(s for s in form.statements if s.kind == "loop")
    lines.append(f"    for {loop.var} in range({loop.count}):")
    q = 0
    for s in inner:
        lines.append(f"        {s.target} = {_print(s.value)}")
        if has_call(s.value):
            lines.append(f"        TT[{loop.var}, {q}] = {s.target}")
            q += 1
    return "\n".join(lines) + "\n"
