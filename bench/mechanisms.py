"""What each speed mechanism buys: the time with it and without it, measured side by side.

Usage: python bench/mechanisms.py [--rounds N] [--only NAME,...] [--scope command|point|study] [--tree SPEC]
                                  [--keep DIR] [--stop T] [--json FILE]
       python bench/mechanisms.py --list

The tree measured (``--tree``, default ``HEAD``: ``git archive`` of the committed tree, see
``bench/trees.py``) is copied once per mechanism and the copy patched so that the mechanism is
off; the patches are data below (file, text to find, replacement), and a patch whose text is not
found exactly once stops the script before anything is measured. Two mechanisms are turned off
by the environment instead (the extraction cache: ``PPTC_EXTRACT_DIR`` under a regular file, where
:mod:`pptc.master.extraction` falls back to a temporary extraction per instance). Every tree -
the unpatched one and each copy - has its own ``PPTC_FMU_DIR`` (built with ``pptc build`` from
that tree outside the timing: the controller and plant code run inside the FMUs, so a patch to
``controller/``, ``plant/`` or ``fmus/`` acts only through FMUs built from the patched copy) and its
own ``PPTC_EXTRACT_DIR``. One untimed run of each tree warms its caches.

Scopes, by what the mechanism acts on:

- ``command`` - the whole ``pptc run scenarios/example1.toml`` (50 s at 1 ms, figures included):
  wall time, CPU time (``os.wait4``: the command and the children it waited for) and the loop's
  ``wall_s``;
- ``point`` - a study point: ``pptc sweep --workers 1`` of Example 2 over 0..10 s with 16 points
  and with 4 (``bench/sweep_points.py``); a point's marginal cost is the slope between the two, in
  all (loop included) and beyond its loop; the gain is the difference of the beyond-loop slopes
  (these mechanisms act outside the loop; the slopes in all carry the loops' own noise);
- ``study`` - the whole 4-point study's wall time.

``--only "GIL kept in FMI calls"`` measures a mechanism that the code no longer has (the patch puts
it back; not in the default set): what it would buy back.

Each round runs, for every mechanism, the tree with it and the copy without it one after the other
(the order turned each round); N rounds (default 7). Printed per mechanism: the medians with and
without, and the gain (without - with) as the median of the run-by-run differences, in seconds
(ms for a point) and in per cent of what it acts on, with the min-max of those differences (command
scope: also the difference between the best runs, which a busy machine disturbs least); and
whether the last runs' results.csv (command scope: and PNGs) are byte-identical with and without.
"""

from __future__ import annotations

import argparse
import filecmp
import shutil
import statistics
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sweep_points import point_costs, studies, sweep  # noqa: E402
from trees import build, check_tree, copy_tree, make_tree, run_example1, tree_env  # noqa: E402


@dataclass
class Mechanism:
    name: str
    where: str
    what: str
    scope: str
    patches: list = field(default_factory=list)     # (file, find, replace)
    no_extraction_cache: bool = False
    restores: bool = False      # a mechanism no longer in the code: the patch puts it back (not in the default set)


_GENERIC_THETA = ("lambda thetas, g, E, F: [[e * tj + f * gj for tj, gj in zip(th, gi)] "
                  "for e, f, th, gi in zip(E, F, thetas, g)]")   # PPTCLaw.theta_step's arithmetic, E and F given

MECHANISMS = [
    Mechanism("law codegen", "controller/lawgen.py compile_law, compile_theta_step (controller/controller.py)",
              "the MTN law and the theta update as straight-line code for the configuration", "command",
              [("controller/controller.py",
                "        self._evaluate = compile_law(self.law)\n        self._step = compile_theta_step(self.law.sizes)\n",
                f"        self._evaluate = None\n        self._step = {_GENERIC_THETA}\n")]),
    Mechanism("plant codegen", "plant/codegen.py advance_source (plant/models.py, plant/plant.py)",
              "the plant's RK4 with the right-hand side written in", "command",
              [("plant/plant.py", '        advance = self._advance\n',
                "        advance = None\n")]),
    Mechanism("rows through orjson", "pptc/results/rowformat.py ORJSON_MATCHES_REPR",
              "result rows formatted by orjson (repr's digits in compiled code), not repr", "command",
              [("pptc/results/rowformat.py", "ORJSON_MATCHES_REPR = check_orjson()\n",
                "ORJSON_MATCHES_REPR = False\n")]),
    Mechanism("raw FMI calls", "pptc/master/access.py Access, instance2.py stepper, fmpy_internals.raw",
              "gets, sets and doStep as prepared ctypes calls without argtypes, not fmpy's getReal/setReal/doStep",
              "command",
              [("pptc/master/access.py",
                '    __slots__ = ("func", "component", "vrs", "n", "values", "name", "owner")\n',
                '    __slots__ = ("func", "component", "vrs", "n", "values", "name", "owner", "fmpy_call", "vr_list")\n'),
               ("pptc/master/access.py", "    CONVERTS = False\n", "    CONVERTS = True\n"),
               ("pptc/master/access.py",
                "        self.vrs = (c_uint * len(vrs))(*vrs)\n        self.values = (CTYPE[type_] * len(vrs))()\n",
                "        self.vrs = (c_uint * len(vrs))(*vrs)\n        self.values = (CTYPE[type_] * len(vrs))()\n"
                "        self.vr_list = list(vrs)\n"
                "        self.fmpy_call = getattr(owner.fmu, fname[4].lower() + fname[5:])   # fmpy's getReal ...\n"),
               ("pptc/master/access.py",
                "        status = self.func(*self.arguments())\n        if status > 1:\n"
                "            self.owner.failed(self.name, status)\n        return self.values\n",
                "        return self.fmpy_call(self.vr_list)\n"),
               ("pptc/master/access.py",
                "        self.values[:] = values\n        status = self.func(*self.arguments())\n        if status > 1:\n"
                "            self.owner.failed(self.name, status)\n",
                "        self.fmpy_call(self.vr_list, values)\n"),
               ("pptc/master/instance2.py",
                "        def step(t):\n            self.time = t_arg.value = t\n"
                "            status = do_step(component, t_arg, h_arg, no_set_state)\n            if status > 1:\n"
                "                failed(status, t, h)\n",
                "        fmpy_step = self.fmu.doStep\n\n        def step(t):\n            self.time = t\n"
                "            fmpy_step(t, h)\n")]),
    Mechanism("adapter requests", "fmus/core.py Adapter.get_floats/set_floats/get_integers (fmus/fmi2_script.py)",
              "each request of value references compiled once into a reader or writer, not pythonfmu's "
              "generic get_real/set_real", "command",
              [("fmus/fmi2_script.py",
                "    get_real = _adapter.get_floats\n    set_real = _adapter.set_floats\n"
                "    get_integer = _adapter.get_integers\n", "")]),
    Mechanism("fewer reads", "pptc/master/schedule.py fewer_reads (pptc/master/algorithm.py)",
              "a Gauss-Seidel read that feeds no input joins the instance's last read (8 calls a step, not 9)",
              "command",
              [("pptc/master/algorithm.py",
                '        stages = fewer_reads(plan.stages) if plan is self.plan and self.order == "gauss-seidel" '
                "else plan.stages\n", "        stages = plan.stages\n")]),
    Mechanism("kept columns", "pptc/results/writer.py ResultsWriter._keep, kept_columns",
              "the figures' and the spectrum's columns kept in memory as written, not read back from results.csv",
              "command",
              [("pptc/results/writer.py",
                "        self._kept_names = kept if self._numbers is not None else None\n",
                "        self._kept_names = None\n")]),
    Mechanism("drawing child", "pptc/figures/drawing_child.py DrawingChild (pptc/runner/execute.py _start_drawing)",
              "matplotlib imported in a child during the loop, the figures drawn there (not in the run's process)",
              "command",
              [("pptc/runner/execute.py", "    drawer = _start_drawing() if figures else None\n",
                "    drawer = None\n")]),
    Mechanism("drawing fork", "pptc/figures/drawing_child.py drawing_processes, serve",
              "the drawing child forks: two processes draw half the figures each (two cores)", "command",
              [("pptc/figures/drawing_child.py", "    return 2 if cores >= 2 else 1\n", "    return 1\n")]),
    Mechanism("extraction cache (run)", "pptc/master/extraction.py extract",
              "each FMU extracted and compiled once, reused by later instances and runs", "command",
              no_extraction_cache=True),
    Mechanism("extraction cache (point)", "pptc/master/extraction.py extract",
              "each FMU extracted and compiled once, reused by later instances and points", "point",
              no_extraction_cache=True),
    Mechanism("persistent workers", "pptc/studies/pool.py execute, worker.py Worker",
              "one worker process runs many points (not a process per point, run_in_subprocess)", "point",
              [("pptc/studies/pool.py", "        return run_point(spec, local.worker.run)\n",
                "        return run_point(spec, run_in_subprocess)\n")]),
    Mechanism("matplotlib preload", "pptc/figures/mpl.py preload (pptc/studies/sweep.py run_study)",
              "the study's parent imports matplotlib in a thread while the points run", "study",
              [("pptc/studies/sweep.py", "        preload()           # matplotlib is imported while the points run\n",
                "        pass\n")]),
    Mechanism("workers not waited for", "pptc/studies/sweep.py run_study (ending), worker.py reap",
              "the study writes its table and figures while its workers exit", "study",
              [("pptc/studies/sweep.py",
                "(lambda: bar.update(1)) if bar is not None else (lambda: None), ending):",
                "(lambda: bar.update(1)) if bar is not None else (lambda: None), None):")]),
    Mechanism("GIL kept in FMI calls", "pptc/master/fmpy_internals.py raw (PyDLL until 565c453, removed in e707746)",
              "a pythonfmu FMU's functions called without releasing the GIL (it takes it back at once in the "
              "same thread)", "command",
              [("pptc/master/fmpy_internals.py", "    func = slave.dll[name]\n",
                "    from ctypes import PyDLL\n    func = PyDLL(slave.dll._name, handle=slave.dll._handle)[name]\n")],
              restores=True),
]


def apply_patches(tree: Path, patches) -> None:
    """Apply ``patches`` to ``tree``; stops the script when a text is not found exactly once."""
    for file, find, replace in patches:
        path = tree / file
        text = path.read_text()
        count = text.count(find)
        if count != 1:
            raise SystemExit(f"patch does not apply: {file}: the text to find occurs {count} times, not once:\n{find}")
        path.write_text(text.replace(find, replace))


def _identical(a: Path, b: Path, pngs: bool) -> bool:
    names = ["results.csv"] + (sorted(p.name for p in a.glob("*.png")) if pngs else [])
    if pngs and sorted(p.name for p in a.glob("*.png")) != sorted(p.name for p in b.glob("*.png")):
        return False
    return all(filecmp.cmp(a / n, b / n, shallow=False) for n in names)


class Bench:
    def __init__(self, tmp: Path, tree_spec: str, mechanisms: list, stop: float | None = None) -> None:
        self.tmp, self.extra = tmp, ([] if stop is None else ["--stop", repr(stop)])
        base, self.label = make_tree(tree_spec, tmp, "tree-with")
        self.trees = {"with": base}
        self.envs = {"with": tree_env(base, tmp / "fmus-with", tmp / "extract-with")}
        check_tree(base, self.envs["with"])
        build(base, self.envs["with"])
        (tmp / "a-regular-file").write_text("PPTC_EXTRACT_DIR below a regular file: no extraction cache\n")
        for i, m in enumerate(mechanisms):
            key = m.name
            tree = copy_tree(base, tmp / f"tree-{i:02d}") if m.patches else base
            apply_patches(tree, m.patches)
            extract = tmp / "a-regular-file" / "cache" if m.no_extraction_cache else tmp / f"extract-{i:02d}"
            fmus = tmp / f"fmus-{i:02d}"
            shutil.copytree(tmp / "fmus-with", fmus)      # up to date unless the patch touches what they hold
            self.trees[key], self.envs[key] = tree, tree_env(tree, fmus, extract)
            check_tree(tree, self.envs[key])
            build(tree, self.envs[key])
        self.study16, self.study4 = studies(tmp)

    def out(self, key: str, kind: str) -> Path:
        return self.tmp / f"out-{kind}-{key.replace(' ', '_').replace('(', '').replace(')', '')}"

    def measure(self, key: str, scope: str) -> dict:
        tree, env = self.trees[key], self.envs[key]
        if scope == "command":
            wall, cpu, loop = run_example1(tree, env, self.out(key, "run"), *self.extra)
            return {"wall": wall, "cpu": cpu, "loop": loop}
        few = sweep(self.study4, self.out(key, "study4"), tree, env)
        if scope == "study":
            return {"wall": few["wall"], "cpu": few["cpu"]}
        big = sweep(self.study16, self.out(key, "study16"), tree, env)
        return point_costs(big, few)


def _ms(x: float) -> str:
    return f"{1e3 * x:.0f}"


def report(m: Mechanism, on: list, off: list, identical: bool) -> None:
    sign = -1 if m.restores else 1      # a restored mechanism: what putting it back buys

    def diffs(q):
        return [sign * (b[q] - a[q]) for a, b in zip(on, off)]

    def pct(q, base):
        return [100 * sign * (b[q] - a[q]) / a[base] for a, b in zip(on, off)]

    def cell(values, fmt=lambda v: f"{v:.3f}", unit=""):
        return f"{fmt(statistics.median(values))}{unit} ({fmt(min(values))}..{fmt(max(values))})"

    med = lambda runs, q: statistics.median(r[q] for r in runs)  # noqa: E731
    print(f"\n{m.name} - {m.where}\n  {m.what}")
    if m.restores:
        print("  NOT in the code: 'without' below is the tree with it put back, the gain what putting it back buys")
    if m.scope == "command":
        for q, title in (("wall", "whole command wall"), ("cpu", "whole command CPU"), ("loop", "loop wall_s")):
            best = sign * (min(r[q] for r in off) - min(r[q] for r in on))
            print(f"  {title:20} with {med(on, q):6.3f} s, without {med(off, q):6.3f} s; gain "
                  f"{cell(diffs(q), unit=' s')}, {cell(pct(q, q), lambda v: f'{v:.1f}', ' %')} of the {title}; "
                  f"best runs: gain {best:.3f} s")
    elif m.scope == "point":
        print(f"  a point in all (loop included): with {_ms(med(on, 'point'))} ms, without {_ms(med(off, 'point'))} ms;"
              f" beyond its loop: with {_ms(med(on, 'beyond'))} ms, without {_ms(med(off, 'beyond'))} ms")
        # the mechanisms act beyond the loop: the gain is the difference of the beyond-loop slopes (the
        # slopes in all carry the points' own loop times, whose noise would swamp it)
        print(f"  gain per point {cell(diffs('beyond'), _ms, ' ms')}, {cell(pct('beyond', 'point'), lambda v: f'{v:.1f}', ' %')}"
              f" of a point in all, {cell(pct('beyond', 'beyond'), lambda v: f'{v:.0f}', ' %')} of its cost beyond "
              f"its loop")
        print(f"  fixed cost of a study: with {med(on, 'fixed'):.2f} s, without {med(off, 'fixed'):.2f} s")
    else:
        print(f"  4-point study wall with {med(on, 'wall'):.3f} s, without {med(off, 'wall'):.3f} s; gain "
              f"{cell(diffs('wall'), unit=' s')}, {cell(pct('wall', 'wall'), lambda v: f'{v:.1f}', ' %')} of the study")
    print(f"  results {'byte-identical' if identical else 'DIFFER'} with and without")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--only", help="comma-separated mechanism names (see --list)")
    ap.add_argument("--scope", choices=("command", "point", "study"))
    ap.add_argument("--tree", default="HEAD", help="a source folder or git revision (default HEAD)")
    ap.add_argument("--list", action="store_true", help="list the mechanisms and check that every patch applies")
    ap.add_argument("--keep", type=Path, help="make the trees and run folders here (default: a temporary folder)")
    ap.add_argument("--stop", type=float, help="a shorter Example 1 (a quick check of the patches, not a measurement)")
    ap.add_argument("--json", type=Path, help="also write every run's numbers here (before the report)")
    args = ap.parse_args(argv)
    chosen = [m for m in MECHANISMS if (m.name in args.only.split(",") if args.only else not m.restores)
              and (not args.scope or m.scope == args.scope)]
    if args.only and len(chosen) != len(args.only.split(",")):
        raise SystemExit(f"unknown mechanism in --only; known: {', '.join(m.name for m in MECHANISMS)}")
    tmp = args.keep or Path(tempfile.mkdtemp(prefix="pptc-mechanisms-"))
    tmp.mkdir(parents=True, exist_ok=True)
    if args.list:
        base, _ = make_tree(args.tree, tmp, "tree-check")
        for m in MECHANISMS:
            apply_patches(copy_tree(base, tmp / "tree-check-copy"), m.patches)
            print(f"{m.name:28} {m.scope:8} {m.where}")
        print("every patch applies")
        return
    bench = Bench(tmp, args.tree, chosen, args.stop)
    for m in chosen:                                    # warm-up: extraction, bytecode, page cache
        bench.measure("with", m.scope)
        bench.measure(m.name, m.scope)
    got = {m.name: ([], []) for m in chosen}
    for r in range(args.rounds):
        for m in chosen:
            order = (0, 1) if (r + chosen.index(m)) % 2 == 0 else (1, 0)
            for side in order:
                got[m.name][side].append(bench.measure("with" if side == 0 else m.name, m.scope))
        print(f"round {r + 1} of {args.rounds} done", file=sys.stderr, flush=True)
    if args.json:
        import json

        args.json.write_text(json.dumps({"tree": bench.label, "rounds": args.rounds,
                                         "runs": {k: {"with": on, "without": off} for k, (on, off) in got.items()}},
                                        indent=1))
    print(f"{bench.label}: {args.rounds} interleaved rounds; medians, (min..max) of the run-by-run differences")
    for m in chosen:
        on, off = got[m.name]
        if m.scope == "command":
            same = _identical(bench.out("with", "run"), bench.out(m.name, "run"), pngs=True)
        else:
            kind = "study16" if m.scope == "point" else "study4"
            a, b = bench.out("with", kind), bench.out(m.name, kind)
            same = all(filecmp.cmp(pa / "results.csv", b / "points" / pa.name / "results.csv", shallow=False)
                       for pa in sorted((a / "points").iterdir()) if (pa / "results.csv").is_file())
        report(m, on, off, same)


if __name__ == "__main__":
    main()
