"""The figure phase of ``pptc run`` (the time in ``pptc.runner.execute._figures``, after the loop): the
figures drawn in the run's process, by the drawing child without its fork (one process draws them
all), and by the drawing child as ``pptc run`` uses it (it forks once given two cores, two processes
draw half each), measured side by side (interleaved runs, the order turned each round), medians of N.

Usage: python bench/figures.py [--repeat N] [--scenario FILE.toml] [--before DIR] [--wait-idle S]

Each measurement is a whole run of the scenario (default ``scenarios/example1.toml``, 50,000
steps) in a fresh process, so that the child imports matplotlib during the loop as in
``pptc run``. Rows:

- in process - no drawing child (``pptc.runner.execute._start_drawing`` returns None): matplotlib
  imported and the figures drawn after the loop, in the run's process;
- one process - :class:`pptc.figures.drawing_child.DrawingChild` told to draw with one process
  (``drawing_processes`` returns 1: no fork);
- child + fork - the drawing child as ``pptc run`` uses it (``drawing_processes()``: 2 on two cores);
- before - with ``--before DIR``: the same run with the pptc of another source tree of the current
  layout (e.g. ``git archive <commit> | tar -x -C DIR``), its own figure machinery.

FMUs from ``$PPTC_FMU_DIR`` (default: a temporary folder, built first). Every row's PNG files are
compared with the first row's, byte for byte.

The fork only helps when a second core is free after the loop: on a shared machine, another job on
a core makes the two processes share one and the phase takes as long as with one. ``--wait-idle S``
waits up to S seconds before each run for a second in which the machine is at least 90 % idle (the
runs that started without one are counted).
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, sys, time
from pathlib import Path
import pptc.runner.execute as R
from pptc.fmubuild import VARIANTS
from pptc.config.scenario import load_scenario

processes, scenario, out = int(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
if processes == 0:
    R._start_drawing = lambda: None                  # drawn in this process
elif processes == 1:
    import pptc.figures.drawing_child as D
    D.drawing_processes = lambda: 1                  # the child draws everything itself, no fork
timing = {}
figures = R._figures

def timed(*args):
    t = time.perf_counter()
    try:
        return figures(*args)
    finally:
        timing["figures_s"] = time.perf_counter() - t

R._figures = timed
outcome = R.run_scenario(load_scenario(scenario, [v.name for v in VARIANTS]), out, quiet=True)
print(json.dumps({"status": outcome.status, "figures": outcome.summary["figures"], "pptc": R.__file__, **timing}))
"""


def _run(tree: Path, processes: int, scenario: Path, out: Path, fmu_dir: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "PPTC_FMU_DIR": str(fmu_dir)}
    out.mkdir(parents=True, exist_ok=True)
    for f in out.iterdir():
        f.unlink()
    done = subprocess.run([sys.executable, "-c", CHILD, str(processes), str(scenario), str(out)], env=env,
                          cwd=out, check=True, capture_output=True, text=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["status"] == "ok" and result["figures"], result
    assert Path(result["pptc"]).resolve().is_relative_to(tree.resolve()), (result["pptc"], tree)
    return result


def _idle_share(seconds: float = 1.0) -> float:
    """The share of CPU time idle over the next ``seconds`` (``/proc/stat``)."""
    def sample():
        values = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
        return values[3] + values[4], sum(values)
    idle0, total0 = sample()
    time.sleep(seconds)
    idle1, total1 = sample()
    return (idle1 - idle0) / max(1, total1 - total0)


def _wait_idle(limit: float) -> bool:
    """Wait up to ``limit`` seconds for an idle second; whether there was one."""
    deadline = time.monotonic() + limit
    while True:
        if _idle_share() >= 0.9:
            return True
        if time.monotonic() > deadline:
            return False


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5, help="runs per row (default 5); medians reported")
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "example1.toml")
    ap.add_argument("--before", type=Path, metavar="DIR", help="also time the pptc of this source tree")
    ap.add_argument("--wait-idle", type=float, metavar="S", default=0.0,
                    help="before each run, wait up to S s for an idle second (default 0: no wait)")
    args = ap.parse_args(argv)
    from pptc.fmubuild import build_all

    tmp = Path(tempfile.mkdtemp(prefix="pptc_bench_figures_"))
    fmu_dir = Path(os.environ.get("PPTC_FMU_DIR") or tmp / "fmus")
    build_all(fmu_dir, log=lambda *_: None)
    scenario = args.scenario.resolve()
    rows = {"in process": (ROOT, 0), "one process": (ROOT, 1), "child + fork": (ROOT, 2)}
    if args.before:
        rows["before"] = (args.before.resolve(), 2)
    times: dict[str, list[float]] = {name: [] for name in rows}
    names = list(rows)
    busy = 0
    for i in range(args.repeat):
        for name in names[i % len(names):] + names[:i % len(names)]:
            tree, processes = rows[name]
            if args.wait_idle > 0 and not _wait_idle(args.wait_idle):
                busy += 1
            result = _run(tree, processes, scenario, tmp / name.replace(" ", "_"), fmu_dir)
            times[name].append(result["figures_s"])
    first = tmp / names[0].replace(" ", "_")
    for name in names[1:]:
        folder = tmp / name.replace(" ", "_")
        pngs = sorted(p.name for p in first.glob("*.png"))
        assert pngs == sorted(p.name for p in folder.glob("*.png")), name
        for png in pngs:
            assert filecmp.cmp(first / png, folder / png, shallow=False), (name, png)
    print(f"figure phase of pptc run {scenario.name} (time in pptc.runner.execute._figures), medians of {args.repeat} "
          f"interleaved runs, {os.cpu_count()} cores")
    print(f"{'':14} {'median s':>9} {'min-max s':>13}")
    for name, vals in times.items():
        print(f"{name:14} {statistics.median(vals):9.3f} {min(vals):6.3f}-{max(vals):<6.3f}")
    one = statistics.median(times["one process"])
    print(f"\nchild + fork / one process = {statistics.median(times['child + fork']) / one:.2f}, "
          f"one process / in process = {one / statistics.median(times['in process']):.2f}; "
          f"PNG files identical in every row ({len(list(first.glob('*.png')))} files)")
    if args.wait_idle > 0:
        print(f"{busy} of {args.repeat * len(names)} runs started without an idle second")


if __name__ == "__main__":
    main()
