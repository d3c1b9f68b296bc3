"""The whole run of a chunk of points as one kernel, printed from the law's and the plant's forms.

:func:`run_source` prints ``run(...)``: for each point ``p`` of a chunk, its whole closed loop with
no Python between the steps. The time loop holds, in the order :mod:`pptc.batch.loop` runs them
(the FMUs' sampled-data semantics):

1. the law (:func:`pptc.controller.lawgen.law_form`), its statements inlined, at the controller's
   clock (t0, then t_{k-1} + h); a bound violation skips the rest of the law; a command that is not
   finite, or a violated sample, holds the last valid v;
2. the actuator limits (the description's, as :meth:`pptc.plant.limits.ActuatorLimiter.preview`:
   ``max`` and ``min`` with Python's choice on ties) and the hysteresis jump (eq. 2);
3. the metrics: running maxima as ``if r > max`` (a NaN never replaces one), the total variation,
   e1^2 into the RMS ring (or its running sum), the recorded v at the decimated points;
4. at the last point the run ends ``ok``; before it, the plant's RK4 step
   (:attr:`pptc.plant.PlantDescription.step_form`, inlined), then the point ends if its sample or step
   failed (code 1 bound violated, 2 command not finite, 3 plant), or ``stopped`` (4) at its
   ``LIMIT``; otherwise the exact weight update theta <- E theta + F g.

Every name of a form is prefixed (``l_`` for the law's, ``q_`` for the plant's) so the two forms'
names never meet; the law reads the plant's states directly. What depends on the time alone is
computed once per chunk for every step by ``prepare(...)`` from the same expressions (so the same
values): the law's funnel and internal reference (``SH[k, q]``, read by the points whose ``time``
constants are those of the chunk's first point, ``SAME[p]``), the plant's calls of the time
(``TT[k, j, q]``). The RMS ring is one row for the chunk (``RING``), reused point after point.
"""

from __future__ import annotations

import ast
import copy

from ..plant.codeform import has_call, print_expr
from .kernel_source import LAW_KERNEL, PLANT_KERNEL, hoisted_lets, time_lets

__all__ = ["run_source", "prepare_source", "CODES", "RUN_ARGUMENTS"]

CODES = {0: ("ok", None), 1: ("bound_violated", "violated"), 2: ("error", "invalid"), 3: ("error", "plant"),
         4: ("stopped", "linked")}
"""A point's end code in ``CODE[p]`` -> (status, the kind of its message in :mod:`pptc.batch.loop`)."""

RUN_ARGUMENTS = ("t0", "h", "steps", "dec", "window", "substeps", "use_yr", "YR", "SAME", "SH", "TT", "C", "PP", "S",
                 "X0", "V0", "A0", "HYS", "LIM", "EF", "LIMIT", "LABEL", "LABEL_LIMIT", "KEND", "CODE", "MET", "ROWS",
                 "REC", "XEND", "RING")
"""``run``'s arguments, in order (:mod:`pptc.batch.run_kernel` names them so)."""

LIMIT_COLUMNS = ("v_min", "v_max", "v_rate_max")
"""The columns of ``LIM`` (a description's limits that are absent are never read)."""


def _call(name: str) -> str:
    return "abs" if name == "abs" else "float" if name == "float" else f"math.{name}"


class _Renamed(ast.NodeTransformer):
    """A copy of a tree with every name read renamed (the functions called keep theirs)."""

    def __init__(self, side: "_Side") -> None:
        self.side = side

    def visit_Name(self, node):
        return ast.Name(id=self.side.name(node.id), ctx=ast.Load())

    def visit_Call(self, node):
        return ast.Call(func=node.func, args=[self.visit(a) for a in node.args], keywords=[])


class _Side:
    """One form's names in the kernel: ``prefix + name``, or what ``mapping`` says."""

    def __init__(self, prefix: str, mapping: dict) -> None:
        self.prefix, self.mapping = prefix, mapping

    def name(self, name: str) -> str:
        return self.mapping.get(name, self.prefix + name)

    def target(self, target) -> str:
        if isinstance(target, str):
            return self.name(target)
        raise ValueError("a tuple target (an RBF basis) is not in the whole-run kernel")

    def expr(self, tree) -> str:
        return print_expr(_Renamed(self).visit(copy.deepcopy(tree)), call=_call)


def _flat(names) -> list:
    if isinstance(names, tuple):
        return [leaf for item in names for leaf in _flat(item)]
    return [names]


def _input(form, argument: str):
    return dict(form.inputs)[argument]


def _sides(law, step) -> tuple[_Side, _Side]:
    """The law's and the plant's names: the law's states are the plant's, its time the clock."""
    plant_x = _flat(_input(step, "x"))
    plant = _Side("q_", {"t0": "t", "h": "h", "substeps": "substeps", "aleph": "aleph"})
    mapping = {"t": "clock"} | {x: plant.name(px) for x, px in zip(_flat(_input(law, "x")), plant_x)}
    return _Side("l_", mapping), plant


def _law_lines(law, side: _Side, tail: list) -> list[str]:
    """The law's statements at step k; the lines ``tail`` close the branch of a sample that holds."""
    hoisted = {id(s): q for q, s in enumerate(hoisted_lets(law, LAW_KERNEL))}
    lines: list[str] = []
    indent = ""
    for s in law.statements:
        if s.kind == "guard":
            lines += [f"{indent}if {side.expr(s.condition)}:", f"{indent}    violated = True", f"{indent}else:"]
            indent += "    "
            continue
        if s.kind != "let":
            raise ValueError(f"a {s.kind} statement in the law is not in the whole-run kernel")
        name, value, q = side.target(s.target), side.expr(s.value), hoisted.get(id(s))
        if s.default:
            lines += [f"{indent}if use_yr:", f"{indent}    {name} = YR[k]"]
            lines += [f"{indent}elif same:", f"{indent}    {name} = SH[k, {q}]"] if q is not None else []
            lines += [f"{indent}else:", f"{indent}    {name} = {value}"]
        elif q is not None:
            lines += [f"{indent}if same:", f"{indent}    {name} = SH[k, {q}]", f"{indent}else:",
                      f"{indent}    {name} = {value}"]
        else:
            lines.append(f"{indent}{name} = {value}")
    return lines + [indent + line for line in tail]


def _weights(law) -> list[list[str]]:
    """The weight names of each network (the law's ``thetas`` input)."""
    return [list(names) for names in _input(law, "thetas")]


def _law_tail(law, side: _Side) -> list[str]:
    """After a sample that holds: the command and the regressors g (kept for the weight update)."""
    lines = [f"law_v = {side.expr(law.output('v'))}"]
    for i, trees in enumerate(law.output("g")):
        lines += [f"rg{i}_{j} = {side.expr(tree)}" for j, tree in enumerate(trees)]
    return lines


def _plant_lines(step, side: _Side) -> list[str]:
    """The RK4 step from t over h; a lost input gain sets ``lost``; the calls of the time from ``TT``."""
    hoisted = {id(s): q for q, s in enumerate(hoisted_lets(step, PLANT_KERNEL))}

    def block(statements, indent: str, loop: str | None) -> list[str]:
        lines = []
        for s in statements:
            if s.kind == "loop":
                lines.append(f"{indent}for {side.name(s.var)} in range({side.name(s.count)}):")
                lines += block(s.body, indent + "    ", side.name(s.var))
            elif s.kind == "guard":
                lines += [f"{indent}if {side.expr(s.condition)}:", f"{indent}    lost = True"]
            elif id(s) in hoisted:
                lines.append(f"{indent}{side.target(s.target)} = TT[k, {loop}, {hoisted[id(s)]}]")
            else:
                lines.append(f"{indent}{side.target(s.target)} = {side.expr(s.value)}")
        return lines

    lines = block(step.statements, "", None)
    for name, tree in zip(_flat(_input(step, "x")), _flat(step.output("x"))):
        value = side.expr(tree)
        if value != side.name(name):
            lines.append(f"{side.name(name)} = {value}")
    return lines


def _limit_lines(limits) -> tuple[list[str], list[str]]:
    """(the value applied from v, the limiter's memory kept at the hold) for the description's limits."""
    lines = ["a = v"]
    if "v_rate_max" in limits:
        lines += ["if have_prev:", "    room = v_rate * (t_plant - t_prev)", "    lo_ = applied_prev - room",
                  "    a = lo_ if lo_ > a else a", "    hi_ = applied_prev + room", "    a = hi_ if hi_ < a else a"]
    if "v_min" in limits:
        lines.append("a = v_min if v_min > a else a")
    if "v_max" in limits:
        lines.append("a = v_max if v_max < a else a")
    memory = ["applied_prev = a", "t_prev = t_plant", "have_prev = True"] if "v_rate_max" in limits else []
    return lines, memory


_SAMPLE = """\
t = t0 + k * h
clock = t0 if k == 0 else (t0 + (k - 1) * h) + h
violated = False
{law}
if violated:
    invalid = False
elif math.isfinite(law_v):
    invalid = False
    v_out = law_v
else:
    invalid = True
v = v_out
{limits}
dv = a - held
if dv == 0.0:
    new_aleph = aleph
else:
    hc = math.copysign(1.0, dv) * (lam - iota) / hbar
    w0 = aleph - iota * held
    w1 = hc + (w0 - hc) * math.exp(-hbar * abs(dv))
    new_aleph = iota * a + w1
if {ratio} > max_ratio:
    max_ratio = {ratio}
av = abs(v)
if av > max_v:
    max_v = av
aa = abs(new_aleph)
if aa > max_aleph:
    max_aleph = aa
if k > 0:
    tv = tv + abs(v - v_prev)
v_prev = v
e2 = {e1} * {e1}
if use_ring:
    RING[kw] = e2
    kw = 0 if kw + 1 == window else kw + 1
else:
    e2_sum = e2_sum + e2
if kd == 0 or k == steps:
    REC[p, rows] = v
    rows += 1
kd = 0 if kd + 1 == dec else kd + 1
if k == steps:
    break
{memory}
held = a
aleph = new_aleph
lost = False
{plant}
t_plant = t + h
if violated:
    code = 1
elif invalid:
    code = 2
elif lost or not ({finite}):
    code = 3
elif k >= limit:
    code = 4
if code != 0:
    break
{update}
k += 1"""


def _indented(lines, indent: str) -> str:
    return "\n".join(indent + line for line in lines)


def _time_loop(law, step, limits) -> list[str]:
    """The body of the time loop of one point (:data:`_SAMPLE` filled in)."""
    lside, pside = _sides(law, step)
    limit_lines, memory = _limit_lines(limits)
    update = [f"{lside.name(w)} = ee{i} * {lside.name(w)} + ff{i} * rg{i}_{j}"
              for i, names in enumerate(_weights(law)) for j, w in enumerate(names)]
    finite = " and ".join(f"math.isfinite({pside.name(x)})" for x in _flat(_input(step, "x")))
    text = _SAMPLE.format(law=_indented(_law_lines(law, lside, _law_tail(law, lside)), ""),
                          limits=_indented(limit_lines, ""), memory=_indented(memory, ""),
                          plant=_indented(_plant_lines(step, pside), ""), update=_indented(update, ""),
                          ratio=lside.expr(law.output("ratio")), e1=lside.expr(law.output("e1")), finite=finite)
    return [line for line in text.split("\n") if line.strip()]


def _point_start(law, step, limits) -> list[str]:
    """A point's constants, states and accumulators, read or set before its time loop."""
    lside, pside = _sides(law, step)
    lines = [f"{lside.name(name)} = C[p, {i}]" for i, (name, _) in enumerate(law.constants)]
    arrays = {"parameters": "PP", "signs": "S"}
    used: dict = {}
    for name, group in step.constants:
        array = arrays[group]
        lines.append(f"{pside.name(name)} = {array}[p, {used.get(array, 0)}]")
        used[array] = used.get(array, 0) + 1
    lines += [f"{pside.name(x)} = X0[p, {i}]" for i, x in enumerate(_flat(_input(step, "x")))]
    lines += [f"{name} = LIM[p, {i}]" for i, (key, name) in enumerate(zip(LIMIT_COLUMNS, ("v_min", "v_max", "v_rate")))
              if key in limits]
    weights = _weights(law)
    n = len(weights)
    lines += [f"ee{i} = EF[p, {i}]" for i in range(n)] + [f"ff{i} = EF[p, {n + i}]" for i in range(n)]
    lines += [f"{lside.name(w)} = 0.0" for names in weights for w in names]
    lines += [f"rg{i}_{j} = 0.0" for i, names in enumerate(weights) for j in range(len(names))]
    lines += ["same = SAME[p]", "iota = HYS[p, 0]", "lam = HYS[p, 1]", "hbar = HYS[p, 2]", "held = V0[p]",
              "aleph = A0[p]", "v_out = 0.0", "law_v = 0.0", "applied_prev = 0.0", "t_prev = 0.0",
              "have_prev = False", "t_plant = t0", "max_ratio = 0.0", "max_v = 0.0", "max_aleph = 0.0", "tv = 0.0",
              "v_prev = 0.0", "e2_sum = 0.0", "rows = 0", "kw = 0", "kd = 0", "label = LABEL[p]",
              "limit = LIMIT[p] if label < 0 else min(LIMIT[p], LABEL_LIMIT[label])", "code = 0", "k = 0"]
    return lines


def _point_end(law, step) -> list[str]:
    """What a point leaves when it ends at step k (and the earliest failure of its label, if any)."""
    _, pside = _sides(law, step)
    lines = ["KEND[p] = k", "CODE[p] = code", "ROWS[p] = rows"]
    lines += [f"XEND[p, {i}] = {pside.name(x)}" for i, x in enumerate(_flat(_input(step, "x")))]
    lines += ["if label >= 0 and 0 < code < 4 and k < LABEL_LIMIT[label]:", "    LABEL_LIMIT[label] = k",
              "if use_ring:", "    s = 0.0", "    for i in range(min(k + 1, window)):", "        s += RING[i]",
              "else:", "    s = e2_sum", "MET[p, 0] = max_ratio", "MET[p, 1] = s", "MET[p, 2] = max_v",
              "MET[p, 3] = max_aleph", "MET[p, 4] = tv"]
    return lines


def run_source(law, step, limits) -> str:
    """``run(<RUN_ARGUMENTS>)``: the whole run of every point of a chunk (module docstring), for the law
    form ``law``, the RK4 step form ``step`` and the description's actuator ``limits`` (keys)."""
    lines = [f"def run({', '.join(RUN_ARGUMENTS)}):", "    use_ring = steps + 1 > window",
             "    for p in range(C.shape[0]):"]
    lines += ["        " + line for line in _point_start(law, step, limits)]
    lines += ["        while True:"] + ["            " + line for line in _time_loop(law, step, limits)]
    lines += ["        " + line for line in _point_end(law, step)]
    return "\n".join(lines) + "\n"


def prepare_source(law, step) -> str:
    """``prepare(t0, h, steps, substeps, C0, SH, TT)``: what depends on the time alone, for every step:
    the law's ``time`` statements at the controller's clock from the constants ``C0`` (a point's row
    of ``C``) into ``SH[k, q]``, the plant's calls of the time in each substep into ``TT[k, j, q]``."""
    lside, pside = _sides(law, step)
    lines = ["def prepare(t0, h, steps, substeps, C0, SH, TT):"]
    lines += [f"    {lside.name(name)} = C0[{i}]" for i, (name, group) in enumerate(law.constants) if group == "time"]
    lines += ["    for k in range(steps + 1):", "        clock = t0 if k == 0 else (t0 + (k - 1) * h) + h"]
    for q, s in enumerate(hoisted_lets(law, LAW_KERNEL)):
        lines += [f"        {lside.target(s.target)} = {lside.expr(s.value)}",
                  f"        SH[k, {q}] = {lside.target(s.target)}"]
    top, inner = time_lets(step, PLANT_KERNEL)
    loop = next(s for s in step.statements if s.kind == "loop")
    lines += ["    for k in range(steps):", "        t = t0 + k * h"]
    lines += [f"        {pside.target(s.target)} = {pside.expr(s.value)}" for s in top]
    lines.append(f"        for {pside.name(loop.var)} in range(substeps):")
    q = 0
    for s in inner:
        lines.append(f"            {pside.target(s.target)} = {pside.expr(s.value)}")
        if has_call(s.value):
            lines.append(f"            TT[k, {pside.name(loop.var)}, {q}] = {pside.target(s.target)}")
            q += 1
    return "\n".join(lines) + "\n"
