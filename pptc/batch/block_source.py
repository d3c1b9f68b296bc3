"""The whole run of a block of points in lockstep, printed from the law's and the plant's forms.

:func:`block_source` prints ``block(...)``: up to ``BP`` points run together, every value a row of
one flat array (:mod:`pptc.batch.lanes`), the time loop outside, the points inside, in loops that
vectorise between the calls of libm. One step is what :mod:`pptc.batch.loop` does at t_k, with the
FMUs' semantics, as the same operations on the same values:

1. the law (:func:`pptc.controller.lawgen.law_form`) at the controller's clock, for every lane; a
   lane whose sample is violated computes the rest too and never uses it (its command is held);
   the funnel and the internal reference from ``SH[k, q]`` when every lane's ``time`` constants are
   the first point's (``bsame``);
2. the command held on a failed sample, the actuator limits (Python's ``max``/``min`` choices), the
   hysteresis jump (eq. 2), the metrics (maxima as ``if r > max``, the total variation, e1^2 into the
   RMS ring, the recorded v at the decimated points);
3. the RK4 step (its calls of the time alone from ``TT``); then a lane ends with code 1 (bound
   violated), 2 (command not finite), 3 (plant) or 4 (stopped: its ``LIMIT``, or a lane of its label
   failed at this step), and at the last point every lane ends with code 5 (``ok``: the step taken
   there is never read); ended lanes leave their ends and the block (the last lane moves into their
   place); the others take the exact weight update.

All of it is one function, with no call of another: a compiled function that calls another is
compiled again for every literal type it is called with, and type inference of the whole is
quicker in one piece (measured, docs/performance.md).

Booleans are 0.0 and 1.0 in rows; "not finite" is ``not abs(x) <= DBL_MAX``.
"""

from __future__ import annotations

import ast

from ..plant.codeform import expr
from .kernel_names import (LIMIT_COLUMNS, flat, inputs_of, law_time_lets, prepare_lines, sides, step_time_lets,
                           time_calls, weights)
from .lanes import Fill, Lane, Layout, Repeat, Scalar, lane_code

__all__ = ["block_source", "BLOCK_ARGUMENTS", "WIDTH"]

WIDTH = 264
"""Lanes of a block: 256 points, rows padded by 8 (rows 4096 bytes apart alias in the caches)."""

POINTS = 256
"""The points of one block."""

BLOCK_KINDS = (("na", "i"), ("t0", "d"), ("h", "d"), ("steps", "i"), ("dec", "i"), ("window", "i"), ("substeps", "i"),
               ("use_yr", "b"), ("YR", "f1"), ("bsame", "b"), ("SH", "f2"), ("TT", "f3"), ("C0", "f1"), ("KEND", "i1"),
               ("CODE", "i1"), ("MET", "f2"), ("ROWS", "i1"), ("REC", "f2"), ("XEND", "f2"), ("RING", "f1"), ("W", "f1"),
               ("PT", "i1"), ("fresh", "b"))
"""``block``'s arguments in order, each with its kind: ``i`` an integer, ``d`` a float, ``b`` a flag, ``f<d>``
a float64 array of d dimensions, ``i1`` an int64 array (:mod:`pptc.batch.native` passes them as
pointers and sizes)."""

BLOCK_ARGUMENTS = tuple(name for name, _ in BLOCK_KINDS)
"""``block``'s arguments, in order."""

_MAX = "1.7976931348623157e+308"


def _lanes(text: str) -> list[Lane]:
    """The kernel's own statements ``target = expression``, one a line."""
    out = []
    for line in text.strip().splitlines():
        target, _, value = line.partition(" = ")
        out.append(Lane(target.strip(), expr(value)))
    return out


def _flag(side, condition, otherwise: str) -> ast.expr:
    """``1.0 if <condition> else <otherwise>``: a form's check as a 0/1 value."""
    return ast.IfExp(test=side.tree(condition), body=ast.Constant(1.0), orelse=expr(otherwise))


def _law_items(law, side) -> list:
    hoisted = {id(s): q for q, s in enumerate(law_time_lets(law))}
    items: list = []
    for s in law.statements:
        if s.kind == "guard":
            items.append(Lane("violated", _flag(side, s.condition, "0.0")))
            continue
        name, tree, q = side.target(s.target), side.tree(s.value), hoisted.get(id(s))
        choices = [("use_yr", "YR[k]")] if s.default else []
        choices += [("bsame", f"SH[k, {q}]")] if q is not None else []
        items.append(Fill(name, choices, tree) if choices else Lane(name, tree))
    items += [Lane("law_v", side.tree(law.output("v"))), Lane("ratio_", side.tree(law.output("ratio"))),
              Lane("e1_", side.tree(law.output("e1")))]
    for i, trees in enumerate(law.output("g")):
        items += [Lane(f"rg{i}_{j}", side.tree(tree)) for j, tree in enumerate(trees)]
    return items


def _command_items(limits) -> list:
    """The command held or taken, the limits, the hysteresis and the metrics (step 2)."""
    text = f"""
good = (1.0 if abs(law_v) <= {_MAX} else 0.0) if violated == 0.0 else 0.0
invalid = (0.0 if abs(law_v) <= {_MAX} else 1.0) if violated == 0.0 else 0.0
v_out = law_v if good != 0.0 else v_out
v = v_out
a = v
"""
    if "v_rate_max" in limits:
        text += """room = v_rate * dtl
lo_ = applied_prev - room
a = (lo_ if lo_ > a else a) if have_prev != 0.0 else a
hi_ = applied_prev + room
a = (hi_ if hi_ < a else a) if have_prev != 0.0 else a
"""
    text += "a = v_min if v_min > a else a\n" if "v_min" in limits else ""
    text += "a = v_max if v_max < a else a\n" if "v_max" in limits else ""
    text += """dv = a - held
hc = copysign(1.0, dv) * (lam - iota) / hbar
w0 = aleph - iota * held
eh = exp(-hbar * abs(dv))
w1 = hc + (w0 - hc) * eh
new_aleph = aleph if dv == 0.0 else iota * a + w1
max_ratio = ratio_ if ratio_ > max_ratio else max_ratio
av = abs(v)
max_v = av if av > max_v else max_v
aa = abs(new_aleph)
max_aleph = aa if aa > max_aleph else max_aleph
tv = tv + abs(v - v_prev) if k > 0 else tv
v_prev = v
aav = abs(a)
max_va = aav if aav > max_va else max_va
e2 = e1_ * e1_
e2_sum = e2_sum + e2
"""
    text += _at_limit(limits)
    return _lanes(text) + [Lane(f"RING[kw * {WIDTH} + i]", expr("e2"), store=True)]


def _at_limit(limits) -> str:
    """``nsat`` counts the points at a limit, as :class:`pptc.results.metrics.LoopMetrics` does: the
    command changed by the limits, the applied value at v_min or v_max, or moved by v_rate_max h (1 - 1e-9)."""
    text = "hit = 1.0 if a != v else 0.0\n"
    text += "hit = 1.0 if a <= v_min else hit\n" if "v_min" in limits else ""
    text += "hit = 1.0 if a >= v_max else hit\n" if "v_max" in limits else ""
    if "v_rate_max" in limits:
        text += ("hit = (1.0 if abs(a - applied_prev) >= v_rate * h * (1.0 - 1e-9) else hit) if have_prev != 0.0 "
                 "else hit\n")
    return text + "nsat = nsat + hit\n"


def _plant_items(step, side) -> list:
    """The RK4 step: the time's statements first in each substep (scalars, each value its own name)."""
    top, inner = step_time_lets(step)
    scalar_ids = {id(s) for s in top + inner}
    hoisted = {id(s): q for q, s in enumerate(time_calls(step))}

    def block(statements, loop):
        scalars: list[str] = []
        lanes: list = []
        for s in statements:
            if s.kind == "loop":
                lanes.append(Repeat(side.name(s.var), side.name(s.count), block(s.body, side.name(s.var))))
            elif s.kind == "guard":
                lanes.append(Lane("lost", _flag(side, s.condition, "lost")))
            elif id(s) in hoisted:
                name = f"tt{hoisted[id(s)]}"
                scalars.append(f"{name} = TT[k, {loop}, {hoisted[id(s)]}]")
                side.mapping[s.target] = name
            elif id(s) in scalar_ids:
                scalars.append(f"{side.target(s.target)} = {side.expr(s.value)}")
            else:
                side.mapping.pop(s.target, None)
                lanes.append(Lane(side.target(s.target), side.tree(s.value)))
        return ([Scalar(scalars)] if scalars else []) + lanes

    items = block(step.statements, None)
    for name, tree in zip(flat(inputs_of(step, "x")), flat(step.output("x"))):
        if side.expr(tree) != side.name(name):
            items.append(Lane(side.name(name), side.tree(tree)))
    return items


def _end_items(step, side) -> list:
    states = [side.name(x) for x in flat(inputs_of(step, "x"))]
    text = "fin = 1.0\n" + "".join(f"fin = fin if abs({x}) <= {_MAX} else 0.0\n" for x in states)
    text += ("code = 1.0 if violated != 0.0 else (2.0 if invalid != 0.0 else (3.0 if lost != 0.0 else "
             "(3.0 if fin == 0.0 else (4.0 if k >= limit else 0.0))))\n")
    text += "code = 5.0 if k == steps else code\n"
    return _lanes(text)


def _compensated(law) -> bool:
    """The law that knows the actuator (an input ``xi``: docs/equations.md, section 10)."""
    return "xi" in dict(law.inputs)


def _sent_items(law, side) -> list:
    """The law that knows the actuator limits its own command as :meth:`pptc.controller.actuator.
    ActuatorCompensation.limit` does (a command that is not finite stays so); ``dfc_`` is what the
    limits withheld."""
    if not _compensated(law):
        return []
    lo, hi, rate = side.name("cv_min"), side.name("cv_max"), side.name("cv_rate")
    return _lanes(f"""law_c = law_v
use_rate = (1.0 if c_have != 0.0 else 0.0) if {rate} > 0.0 else 0.0
room_c = {rate} * (clock - c_tsent)
lo_c = c_sent - room_c
s_ = (lo_c if lo_c > law_c else law_c) if use_rate != 0.0 else law_c
hi_c = c_sent + room_c
s_ = (hi_c if hi_c < s_ else s_) if use_rate != 0.0 else s_
s_ = {lo} if {lo} > s_ else s_
s_ = {hi} if {hi} < s_ else s_
law_v = s_ if abs(law_c) <= {_MAX} else law_c
dfc_ = s_ - law_c
""")


def _compensation_items(law, side) -> list:
    """The auxiliary states' exact step and the command sent committed (:meth:`pptc.controller.actuator.
    ActuatorCompensation.advance`)."""
    if not _compensated(law):
        return []
    xi = [side.name(x) for x in flat(inputs_of(law, "xi"))]
    n = len(xi) + 1
    drives = [f"dr{j} = {side.name(f'gn{j + 1}')} * {xi[j + 1]}" for j in range(n - 2)]
    drives.append(f"dr{n - 2} = {side.name(f'gn{n - 1}')} * {side.name('iota_c')} * dfc_")
    moves = [f"{x} = ex{j} * {x} + fx{j} * dr{j}" for j, x in enumerate(xi)]
    return _lanes("\n".join(drives + moves + ["c_sent = law_v", "c_tsent = clock", "c_have = 1.0"]))


def _update_items(law, side) -> list:
    return [Lane(side.name(w), expr(f"ee{i} * {side.name(w)} + ff{i} * rg{i}_{j}"))
            for i, names in enumerate(weights(law)) for j, w in enumerate(names)]


def _starts(law, step, limits, side_l, side_p) -> list[tuple[str, tuple | None]]:
    """(row, (input array, column) it starts from, or None: 0.0) for every kept row: the constants,
    the state, the sums. The caller fills them (:data:`STARTS` of the module)."""
    out: list = [(side_l.name(name), ("C", j)) for j, (name, _) in enumerate(law.constants)]
    used: dict = {}
    for name, group in step.constants:
        array = {"parameters": "PP", "signs": "S"}[group]
        out.append((side_p.name(name), (array, used.get(array, 0))))
        used[array] = used.get(array, 0) + 1
    out += [(x, ("X0", j)) for j, x in enumerate(side_p.name(x) for x in flat(inputs_of(step, "x")))]
    out += [(name, ("LIM", j)) for j, (key, name) in enumerate(zip(LIMIT_COLUMNS, ("v_min", "v_max", "v_rate")))
            if key in limits]
    nets = weights(law)
    n = len(nets)
    out += [(f"ee{i}", ("EF", i)) for i in range(n)] + [(f"ff{i}", ("EF", n + i)) for i in range(n)]
    out += [(side_l.name(w), None) for names in nets for w in names]
    out += [(f"rg{i}_{j}", None) for i, names in enumerate(nets) for j in range(len(names))]
    out += [("iota", ("HYS", 0)), ("lam", ("HYS", 1)), ("hbar", ("HYS", 2)), ("held", ("V0", None)),
            ("aleph", ("A0", None)), ("limit", ("LIMIT", None)), ("label", ("LABEL", None))]
    out += [(name, None) for name in ("v_out", "applied_prev", "code", "v", "max_ratio", "max_v", "max_aleph", "tv",
                                      "v_prev", "e2_sum", "max_va", "nsat")]
    if _compensated(law):
        xi = flat(inputs_of(law, "xi"))
        # dfc_ and law_v are read after a lane that ended may have moved into another's place: kept rows
        out += [(side_l.name(x), None) for x in xi] + [(name, None) for name in ("c_sent", "c_tsent", "c_have", "dfc_",
                                                                                  "law_v")]
        out += [(f"ex{j}", ("EX", j)) for j in range(len(xi))] + [(f"fx{j}", ("EX", len(xi) + j)) for j in range(len(xi))]
    return out


_STEP_START = ["t = t0 + k * h", "clock = t0 if k == 0 else (t0 + (k - 1) * h) + h", "dtl = t_plant - t_prev"]


def _after_metrics(layout: Layout) -> list[str]:
    return ["if kd == 0 or k == steps:", "    for i in range(na):", f"        REC[PT[i], rows] = W[{layout.offset('v')} + i]",
            "    rows += 1", "if ring:", "    kw = 0 if kw + 1 == window else kw + 1",
            "kd = 0 if kd + 1 == dec else kd + 1"]


def _step(law, step, limits, layout: Layout, both, kept) -> list[str]:
    side_l, side_p = both
    hold = [Lane("held", expr("a")), Lane("aleph", expr("new_aleph")), Lane("lost", expr("0.0"))]
    hold += [Lane("applied_prev", expr("a"))] if "v_rate_max" in limits else []
    items = [Scalar(_STEP_START)] + _law_items(law, side_l) + _sent_items(law, side_l) + _command_items(limits) + hold
    items += [Scalar(_after_metrics(layout) + ["have_prev = 1.0", "t_prev = t_plant"])]
    items += _plant_items(step, side_p) + [Scalar(["t_plant = t + h"])] + _end_items(step, side_p)
    items += [Scalar(_settle(step, side_p, layout))]
    items += _update_items(law, side_l) + _compensation_items(law, side_l) + [Scalar(["k += 1"])]
    lanes = {name for name, _ in _starts(law, step, limits, *both)} | _lane_targets(items)
    return lane_code(items, layout, kept, lanes)


def _lane_targets(items) -> set:
    out = set()
    for item in items:
        if isinstance(item, Repeat):
            out |= _lane_targets(item.items)
        elif isinstance(item, (Lane, Fill)) and not getattr(item, "store", False):
            out.add(item.target)
    return out


def _finish(step, side_p, layout: Layout) -> list[str]:
    """What lane i leaves when it ends with code ``c_`` (5: the last point, ``ok``)."""
    o = layout.offset
    lines = ["pt_ = PT[i]", "KEND[pt_] = k", "CODE[pt_] = 0 if c_ == 5 else c_", "ROWS[pt_] = rows"]
    lines += [f"XEND[pt_, {j}] = W[{o(side_p.name(x))} + i]" for j, x in enumerate(flat(inputs_of(step, "x")))]
    lines += ["if ring:", "    s_ = 0.0", "    for r_ in range(min(k + 1, window)):",
              f"        s_ += RING[r_ * {WIDTH} + i]", "else:", f"    s_ = W[{o('e2_sum')} + i]"]
    lines += [f"MET[pt_, {j}] = {value}" for j, value in enumerate(
        (f"W[{o('max_ratio')} + i]", "s_", f"W[{o('max_v')} + i]", f"W[{o('max_aleph')} + i]", f"W[{o('tv')} + i]",
         f"W[{o('max_va')} + i]", f"W[{o('nsat')} + i]"))]
    return lines


def _settle(step, side_p, layout: Layout) -> list[str]:
    """The lanes that end at this step: the others of a failed lane's label stop, each leaves its end
    (:func:`_finish`) and the last lane moves into its place; the block ends when none is left."""
    c, lab, rows = layout.offset("code"), layout.offset("label"), len(layout.rows)
    finish = "\n".join("            " + line for line in _finish(step, side_p, layout))
    return f"""ended_ = 0
for i in range(na):
    if W[{c} + i] != 0.0:
        ended_ += 1
if ended_ > 0:
    for i in range(na):
        if 0.0 < W[{c} + i] < 4.0 and W[{lab} + i] >= 0.0:
            for j_ in range(na):
                if W[{c} + j_] == 0.0 and W[{lab} + j_] == W[{lab} + i]:
                    W[{c} + j_] = 4.0
    for i in range(na):
        c_ = int(W[{c} + i])
        if c_ != 0:
{finish}
    i = 0
    while i < na:
        if W[{c} + i] != 0.0:
            na -= 1
            if i != na:
                for r_ in range({rows}):
                    W[r_ * {WIDTH} + i] = W[r_ * {WIDTH} + na]
                PT[i] = PT[na]
                if ring:
                    for r_ in range(window):
                        RING[r_ * {WIDTH} + i] = RING[r_ * {WIDTH} + na]
        else:
            i += 1
    if na == 0:
        break""".split("\n")


def c_parameters() -> list[str]:
    """``block``'s parameters as a C function's: an array of :data:`BLOCK_KINDS` is its pointer
    ``<name>_p`` and its sizes ``<name>_0``..; a flag is an integer."""
    out = []
    for name, kind in BLOCK_KINDS:
        out += [name] if kind in ("i", "d", "b") else [f"{name}_p"] + [f"{name}_{d}" for d in range(int(kind[1]))]
    return out


def _arrays() -> list[str]:
    """The arrays of ``block``'s pointers and sizes (numba's ``carray``: views, nothing copied)."""
    out = []
    for name, kind in BLOCK_KINDS:
        if kind not in ("i", "d", "b"):
            out.append(f"{name} = carray({name}_p, ({', '.join(f'{name}_{d}' for d in range(int(kind[1])))},))")
    return out


def block_source(law, step, limits) -> tuple[str, int, list]:
    """``block(<c_parameters()>)``: the whole run of the ``na`` lanes of a block (module docstring),
    first with ``fresh`` what depends on the time alone into ``SH`` and ``TT`` (the chunk's first
    block, its first point's ``time`` constants ``C0``); the number of rows of ``W``; and where each
    kept row starts from (:func:`_starts`, as (offset, array, column)), which the caller writes into
    ``W`` and ``PT`` (the lanes' points 0..na-1) before the call."""
    both = sides(law, step)
    starts = _starts(law, step, limits, *both)
    layout = Layout(WIDTH)
    kept = [name for name, _ in starts]
    for name in kept:
        layout.add(name)
    body = _step(law, step, limits, layout, both, kept)
    lines = [f"def block({', '.join(c_parameters())}):"] + ["    " + line for line in _arrays()] + ["    if fresh:"]
    lines += ["        " + line.replace("C[0, ", "C0[") for line in prepare_lines(law, step)]
    lines += ["    ring = 1 if steps + 1 > window else 0", "    k = 0", "    rows = 0", "    kw = 0", "    kd = 0",
              "    have_prev = 0.0", "    t_prev = 0.0", "    t_plant = t0", "    while True:"]
    lines += ["        " + line for line in body]
    where = [(layout.offset(name), *(source or (None, None))) for name, source in starts]
    return "\n".join(lines) + "\n", len(layout.rows), where
