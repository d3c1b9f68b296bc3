"""The exchange plan: which values are read and written at a communication point, in what order.

**Gauss-Seidel** (default). At t_k the values flow along the connections in
dependency order, using each FMU's declared output dependencies (FMI 2.0
``ModelStructure``; an output without a ``dependencies`` attribute depends on
all inputs). An output that depends directly on an input is read only after
that input has been set at t_k. The plan is a sequence of stages - read the
outputs that are ready, write the inputs they feed, read the outputs that
became ready, ... - with one batched call per FMU, direction and stage. For
plant + controller: read x (plant), write x (controller), read v (controller),
write v (plant), read aleph (plant). An algebraic loop (a cycle of direct
feedthrough) is a configuration error in this order.

**Jacobi.** At t_k every FMU's outputs are read first (one call per FMU), as
left by the step to t_k with the inputs of t_{k-1}; then every input is
written (one call per FMU). Direct feedthrough is not honoured: a controller's
``v`` read at t_k was computed from the plant state it received at t_{k-1},
which adds one step of delay.

In both, every FMU then steps from t_k to t_k + h.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigurationError

__all__ = ["Stage", "Plan", "make_plan", "fewer_reads"]


@dataclass
class Stage:
    """One batched read or write of some variables of one instance."""

    kind: str                  # "get" or "set"
    instance: str
    variables: list[str]
    slots: list[int]           # get: where values go; set: where values come from


@dataclass
class Plan:
    stages: list[Stage]
    slots: dict[tuple[str, str], int]      # (instance, variable) -> slot of its current value
    n_slots: int


def _depends_on(desc, output: str, connected_inputs: set[str]) -> tuple[set[str], bool]:
    """Connected inputs that ``output`` depends on directly, and whether that was declared.

    From the FMI 2.0 ModelStructure; an output the scenario lists in ``no_feedthrough``
    depends on nothing. The flag is False when the FMU declares no dependencies for
    the output, which then counts as depending on every input.
    """
    if output in getattr(desc, "no_feedthrough", ()):
        return set(), True
    for unknown in desc.md.outputs:
        if unknown.variable.name == output:
            if unknown.dependencies is None:
                return set(connected_inputs), False
            return {d.name for d in unknown.dependencies} & connected_inputs, True
    return set(connected_inputs), False  # not declared as output unknown: assume the worst


def make_plan(instances: dict, connections, record, order: str) -> Plan:
    """Build the exchange plan.

    Parameters
    ----------
    instances : dict
        name -> object with ``md`` (fmpy ModelDescription) and ``variables``.
    connections : list of ((src_inst, src_var), (dst_inst, dst_var))
        Already validated.
    record : list of (inst, var)
    order : "gauss-seidel" or "jacobi"
    """
    sources = {dst: src for src, dst in connections}
    connected_inputs: dict[str, set[str]] = {}
    for (di, dv) in sources:
        connected_inputs.setdefault(di, set()).add(dv)
    # every value the plan must read: connection sources, recorded outputs and other recorded variables
    reads: list[tuple[str, str]] = []
    for key in [src for src, _ in connections] + list(record):
        if key in sources:            # a connected input: its value is its source's
            continue
        if key not in reads:
            reads.append(key)
    slots = {key: i for i, key in enumerate(reads)}
    for dst, src in sources.items():
        slots[dst] = slots[src]

    if order == "jacobi":
        level = {key: 0 for key in reads}
        for dst in sources:
            level[dst] = 1
    elif order == "gauss-seidel":
        level = _gauss_seidel_levels(instances, sources, connected_inputs, reads)
    else:
        raise ConfigurationError(f"unknown order {order!r}; choose gauss-seidel or jacobi", key="order")

    stages: list[Stage] = []
    for lv in range(max(level.values(), default=0) + 1):
        kind, pool = ("get", reads) if lv % 2 == 0 else ("set", list(sources))
        for inst in instances:
            keys = [k for k in pool if k[0] == inst and level[k] == lv]
            if keys:
                stages.append(Stage(kind, inst, [k[1] for k in keys], [slots[k] for k in keys]))
    return Plan(stages, slots, len(reads))


def _loop_message(key, undeclared) -> str:
    message = (f"algebraic loop through {key[0]}.{key[1]}: direct feedthrough in a cycle cannot be ordered; "
               f"use order = \"jacobi\"")
    if undeclared:
        inst, var = undeclared[0]
        message += (f". Cause: {inst}'s FMU declares no output dependencies for {var!r} (its modelDescription.xml "
                    f"has no 'dependencies' attribute, as pythonfmu writes none), so {var!r} counts as depending "
                    f"on every input; if its outputs do not depend directly on its inputs, state it in the "
                    f"scenario: instances.{inst}.no_feedthrough = true (or a list of outputs)")
    return message


def _gauss_seidel_levels(instances, sources, connected_inputs, reads):
    """Even levels read, odd levels write; raises on an algebraic loop."""
    level: dict[tuple[str, str], int] = {}
    visiting: set = set()
    undeclared: list[tuple[str, str]] = []   # outputs on the path that declare no dependencies

    def of(key):
        if key in level:
            return level[key]
        if key in visiting:
            raise ConfigurationError(_loop_message(key, undeclared), key="connections")
        visiting.add(key)
        if key in sources:                                      # an input: one after its source
            lv = of(sources[key]) + 1
        else:
            inst, var = key
            v = instances[inst].variables[var]
            if v.causality == "output":
                deps, declared = _depends_on(instances[inst], var, connected_inputs.get(inst, set()))
                if not declared and deps:
                    undeclared.append(key)
            else:   # parameters, locals, unconnected inputs: read after all inputs of the instance are set
                deps = connected_inputs.get(inst, set())
            lv = max((of((inst, d)) + 1 for d in deps), default=0)
            if lv % 2:   # reads sit on even levels
                lv += 1
        visiting.discard(key)
        if undeclared and undeclared[-1] == key:   # only outputs on the current path are named
            undeclared.pop()
        level[key] = lv
        return lv

    for key in list(reads) + list(sources):
        of(key)
    return level


def fewer_reads(stages: list) -> list:
    """Gauss-Seidel stages with fewer calls: a read that feeds no input at this point (a recorded
    output, like the weight norms, read early only because it has no direct feedthrough) joins
    the instance's last read. Its value is the same there: the inputs written in between are
    ones it does not depend on (otherwise its stage would come after them).

    Parameters
    ----------
    stages : list of Stage
        A Gauss-Seidel plan's stages (:attr:`Plan.stages`); not changed.

    Returns
    -------
    list of Stage
        New stages, in the same order, without those left empty.
    """
    fed = {slot for st in stages if st.kind == "set" for slot in st.slots}
    last = {st.instance: i for i, st in enumerate(stages) if st.kind == "get"}
    out = [Stage(st.kind, st.instance, list(st.variables), list(st.slots)) for st in stages]
    for i, st in enumerate(out):
        if st.kind != "get" or last[st.instance] == i:
            continue
        moved = [j for j, slot in enumerate(st.slots) if slot not in fed]
        target = out[last[st.instance]]
        target.variables += [st.variables[j] for j in moved]
        target.slots += [st.slots[j] for j in moved]
        st.variables = [v for j, v in enumerate(st.variables) if j not in moved]
        st.slots = [s for j, s in enumerate(st.slots) if j not in moved]
    return [st for st in out if st.variables]
