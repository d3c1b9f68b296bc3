"""Compiled kernels of the batch engine (numba, when it is installed): the FMUs' own scalar code,
looped over the points in machine code, so that a batch gives the FMUs' results to the bit.

The numpy path (:mod:`pptc.controller.batch`, :mod:`pptc.plant.batch`) runs each operation over all
points, with numpy's ``exp`` and ``tan``, which differ from libm's in the last bit for about 5 % of
arguments. A kernel instead runs, for each point, the very lines the FMUs run: the scalar law of
:func:`pptc.controller.lawgen.law_source` and the description's RK4 step of
:func:`pptc.plant.codegen.advance_source`, rewritten only where they take or give their values
(``x1, x2, = x`` reads the point's row, ``g0 = [...]`` writes it, the bound violation sets a flag
instead of raising); numba calls libm's functions and, without ``fastmath``, contracts no
multiply-add, so every value is the scalar code's. Measured: ``docs/performance.md``, "The batch
engine".

The generated module is written to the per-user cache folder and compiled with numba's own cache
(``cache=True``): the first batch of a configuration compiles it (seconds), the next ones load it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
import tempfile
from pathlib import Path

from ..controller.lawgen import law_source

__all__ = ["available", "law_kernel_source", "plant_kernel_source", "time_calls", "kernels", "KERNEL_VERSION"]

KERNEL_VERSION = 3
"""Part of every kernel module's name: a change of the rewriting rules makes new modules."""

_LAW_HEAD = "def law(t, use_yr, yr_in, same, ex_same, yr_same, X, TH, C, V, E1, RATIO, BAD, G):"


def available() -> bool:
    """numba can be imported (the kernels are used), else the numpy path runs."""
    try:
        import numba  # noqa: F401
    except Exception:  # noqa: BLE001 - not installed, or broken against this numpy: the numpy path
        return False
    return os.environ.get("PPTC_BATCH_KERNELS", "1") != "0"


def _offsets(sizes) -> list[int]:
    out, total = [], 0
    for s in sizes:
        out.append(total)
        total += s
    return out


def law_kernel_source(n: int, m: int, sizes) -> str:
    """The scalar law of order n, MTN order m as ``law(...)`` over the columns of every point."""
    return _law_kernel(law_source(n, m), n, sizes)


def _law_kernel(source: str, n: int, sizes) -> str:
    offsets = _offsets(sizes)
    constants = ["w1", "w2", "w3", "amp", "freq", "phase", "offset", "lo", "hi", "a", "b", "vf"]
    body = [_LAW_HEAD, "    for p in range(X.shape[0]):"]
    body += [f"        {name} = C[p, {i}]" for i, name in enumerate(constants)]
    body += [f"        k{i} = C[p, {12 + i}]" for i in range(n)] + [f"        r{i} = C[p, {12 + n + i}]" for i in range(n)]
    body.append(f"        iota_c = C[p, {12 + 2 * n}]")
    lines = source.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("    def evaluate("))
    skip = False
    for line in lines[start + 1:]:
        if not line.startswith("        "):
            continue
        text = line[8:]
        if skip:
            skip = False
            continue
        if text == "ex = _exp(-w3 * t)":      # the same for every point when w3 is: computed once, as here
            body += ["        if same:", "            ex = ex_same", "        else:", "            ex = math.exp(-w3 * t)"]
            continue
        if text == "if yr is None:":
            body += ["        if use_yr:", "            yr = yr_in", "        elif same:", "            yr = yr_same",
                     "        else:"]
            continue
        if text.startswith("if ratio >= vf:"):
            body += ["        E1[p] = e1", "        RATIO[p] = ratio", "        if ratio >= vf:", "            BAD[p] = True",
                     "            continue", "        BAD[p] = False"]
            skip = True
            continue
        body += [f"        {out}" for out in _law_line(text, offsets)]
    return "\n".join(body) + "\n"


def _law_line(text: str, offsets) -> list[str]:
    """One line of the scalar law, rewritten where it reads or writes a point's values."""
    m = re.fullmatch(r"((?:x\d+, )+)= x", text)
    if m:
        return [f"{name} = X[p, {int(name[1:])}]" for name in m.group(1).split(", ") if name]
    if re.fullmatch(r"(?:th\d+, )+= thetas", text):
        return []
    m = re.fullmatch(r"((?:a\d+_\d+, )+)= th(\d+)", text)
    if m:
        base = offsets[int(m.group(2))]
        return [f"{name} = TH[p, {base + j}]" for j, name in enumerate(n for n in m.group(1).split(", ") if n)]
    m = re.fullmatch(r"g(\d+) = \[(.*)\]", text)
    if m:
        base = offsets[int(m.group(1))]
        return [f"G[p, {base + j}] = {expr}" for j, expr in enumerate(m.group(2).split(", "))]
    if text.startswith("return _LawOutput("):
        return ["V[p] = v"]
    return [re.sub(r"\b_(exp|sin|cos|tan)\(", r"math.\1(", text)]


def plant_kernel_source(desc) -> str:
    """The description's RK4 step as ``advance(t0, h, substeps, TT, X, ALEPH, PP, S, LOST)`` over every
    point, the calls of the time alone read from ``TT`` (:func:`_plant_pre`), and ``advance_pre``."""
    pre, _ = _plant_pre(desc._advance_source)
    return _plant_kernel(desc._advance_source, list(desc.parameters), desc.order, desc.has_gains) + "\n\n" + pre


def time_calls(desc) -> int:
    """How many calls of the time alone one substep of the description's RK4 step makes."""
    return _plant_pre(desc._advance_source)[1]


_TIME_ONLY = re.compile(r"(\s*)(_c\d+) = _f_(\w+)\(([ta-b0-9.+\-*/() ]*)\)")


def _time_only(line: str):
    """``(indent, name, function, argument)`` of a hoisted call of the time alone (``_c0 = _f_sin(ta)``)."""
    m = _TIME_ONLY.fullmatch(line)
    if m is None or not set(re.findall(r"[A-Za-z_]\w*", m.group(4))) <= {"t", "ta", "tb"}:
        return None
    return m.groups()


def _plant_pre(source: str) -> tuple[str, int]:
    """``advance_pre(t0, h, substeps, TT)``: the step's calls of the time alone, once for all points
    (the same expressions, so the same values), into TT[j, q]; and how many there are per substep."""
    lines = source.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("    def advance("))
    body, count = ["def advance_pre(t0, h, substeps, TT):"], 0
    for line in lines[start + 1:]:
        stripped = line.strip()
        if stripped.startswith(("hs = ", "half = ", "sixth = ", "for j in ", "t = ", "ta = ", "tb = ")):
            body.append(line[4:].replace("_range(", "range("))
            continue
        found = _time_only(line)
        if found:
            indent, _, function, argument = found
            body.append(f"{indent[4:]}TT[j, {count}] = {_MATH.get(function, 'math.' + function)}({argument})")
            count += 1
    return "\n".join(body) + "\n", count


def _plant_kernel(source: str, parameters, n: int, gains: bool) -> str:
    body = ["def advance(t0, h, substeps, TT, X, ALEPH, PP, S, LOST):", "    for p in range(X.shape[0]):",
            "        aleph = ALEPH[p]", "        LOST[p] = False"]
    body += [f"        p_{name} = PP[p, {i}]" for i, name in enumerate(parameters)]
    if gains:
        body += [f"        _s{i} = S[p, {i - 1}]" for i in range(1, n + 1)]
    lines = source.split("\n")
    start = next(i for i, line in enumerate(lines) if line.startswith("    def advance("))
    hoisted = 0
    for line in lines[start + 1:]:
        if not line.startswith("        "):
            continue
        found = _time_only(line)
        if found:
            body.append(f"{found[0]}{found[1]} = TT[j, {hoisted}]")
            hoisted += 1
            continue
        text = line                 # the closure's body (8 spaces) is the loop over the points' body
        stripped = text.strip()
        m = re.fullmatch(r"((?:x\d+, )+)= x", stripped)
        if m:
            body += [f"        {name} = X[p, {int(name[1:]) - 1}]" for name in m.group(1).split(", ") if name]
        elif stripped.startswith("return ["):
            body += [f"        X[p, {i}] = x{i + 1}" for i in range(n)]
        elif stripped.startswith("_lost("):
            body.append(text[: len(text) - len(text.lstrip())] + "LOST[p] = True")
        else:
            body.append(re.sub(r"\b_f_(\w+)\(", lambda mm: f"{_MATH.get(mm.group(1), 'math.' + mm.group(1))}(",
                               text.replace("_range(", "range(")))
    return "\n".join(body) + "\n"


_MATH = {"abs": "abs"}

_FIXED = '''
def hysteresis(V0, A0, V1, IOTA, LAMBDA, HBAR, OUT):
    for p in range(V0.shape[0]):
        v0, aleph0, v1 = V0[p], A0[p], V1[p]
        dv = v1 - v0
        if dv == 0.0:
            OUT[p] = aleph0
        else:
            iota, hbar = IOTA[p], HBAR[p]
            c = math.copysign(1.0, dv) * (LAMBDA[p] - iota) / hbar
            w0 = aleph0 - iota * v0
            w1 = c + (w0 - c) * math.exp(-hbar * abs(dv))
            OUT[p] = iota * v1 + w1


def theta(TH, G, E, F, NET):
    for p in range(TH.shape[0]):
        for j in range(TH.shape[1]):
            i = NET[j]
            TH[p, j] = E[p, i] * TH[p, j] + F[p, i] * G[p, j]
'''


def _module_text(law: str, plant: str) -> str:
    head = ("# generated by pptc.batch.kernel: do not edit\nimport math\nfrom numba import njit\n\n"
            "_jit = njit(cache=True, error_model='numpy')\n\n")
    parts = [law] + plant.strip("\n").split("\n\n\n") + _FIXED.strip("\n").split("\n\n\n")
    return head + "\n\n".join(f"@_jit\n{part.strip()}\n" for part in parts)


def _cache_folder() -> Path:
    try:
        from platformdirs import user_cache_dir

        folder = Path(user_cache_dir("pptc-fmu")) / "kernels"
        folder.mkdir(parents=True, exist_ok=True)
        return folder
    except (ImportError, OSError):
        return Path(tempfile.mkdtemp(prefix="pptc-kernels-"))


_LOADED: dict = {}


def kernels(n: int, m: int, sizes, desc):
    """The compiled module (``law``, ``advance``, ``hysteresis``, ``theta``) of a configuration."""
    text = _module_text(law_kernel_source(n, m, sizes), plant_kernel_source(desc))
    digest = hashlib.sha256(text.encode()).hexdigest()[:20]
    if digest in _LOADED:
        return _LOADED[digest]
    name = f"pptc_kernel_v{KERNEL_VERSION}_{digest}"
    path = _cache_folder() / f"{name}.py"
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        tmp = path.with_name(f".{name}.{os.getpid()}.tmp")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    _LOADED[digest] = module
    return module
