"""Source trees for side-by-side measurements: a folder, or a git revision unpacked with ``git archive``.

Not a benchmark itself: :mod:`before_after`, :mod:`mechanisms`, :mod:`sweep_points` and
:mod:`step_budget` import it.

- :func:`make_tree` - a folder as it is, or ``git archive REV | tar -x -C tmpdir``. A tree of the
  current layout (``pyproject.toml`` maps ``pptc.plant`` to ``plant/``) gets symbolic links
  ``pptc/plant -> ../plant`` (and ``controller``, ``reference``, ``fmus``): the venv's editable
  install of /work/main would otherwise lend that tree /work/main's model folders (its finder
  answers ``pptc.plant`` when the tree's own ``pptc`` has no ``plant``), and the FMUs built from it
  would carry /work/main's models. Older trees have top-level ``plant``, ``controller`` ... found
  through ``cwd``/``PYTHONPATH``.
- :func:`tree_env` - the environment a tree runs in: ``PYTHONPATH`` = the tree (so that every child
  process - drawing child, study workers - imports the same tree), its own ``PPTC_FMU_DIR`` and
  ``PPTC_EXTRACT_DIR``, and without ``PYTHONDONTWRITEBYTECODE`` (set in this machine's environment:
  a fresh tree would otherwise compile every module at every start, as no installed copy does).
- :func:`check_tree` - fails unless ``pptc`` and its model package import from the tree.
- :func:`build` - ``python -m pptc.cli build --quiet`` in the tree (outside any timing).
- :func:`timed` - a command's wall time and CPU time (user + system of it and of the children it
  waited for, from ``os.wait4``).
- :func:`ready_tree` - a tree made, checked and built, with its own FMU and cache folders (the
  kernels one tree compiles are not the other's).
- :func:`monte_carlo_study` - the tree's 10,000-point Monte Carlo of Example 2, or its cut to 200
  points over 0.067 s, written into a folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODEL_FOLDERS = ("plant", "controller", "reference", "fmus")


def revision(spec: str) -> str | None:
    """The full commit of ``spec`` if it names one in this repository (and is not a folder), else None."""
    if Path(spec).is_dir():
        return None
    done = subprocess.run(["git", "rev-parse", "--verify", "--quiet", f"{spec}^{{commit}}"], cwd=ROOT,
                          capture_output=True, text=True)
    return done.stdout.strip() if done.returncode == 0 else None


def new_layout(tree: Path) -> bool:
    """Whether ``tree`` installs its model folders as ``pptc.plant`` ... (the layout since ab25b3d)."""
    try:
        return '"pptc.plant" = "plant"' in (tree / "pyproject.toml").read_text()
    except OSError:
        return False


def link_models(tree: Path) -> None:
    """``pptc/plant -> ../plant`` ... in a tree of the current layout (see the module docstring)."""
    if not new_layout(tree):
        return
    for name in MODEL_FOLDERS:
        link = tree / "pptc" / name
        if not link.exists() and (tree / name).is_dir():
            link.symlink_to(Path("..") / name)


def make_tree(spec: str, parent: Path | None = None, name: str | None = None) -> tuple[Path, str]:
    """``(tree, label)``: the folder ``spec``, or revision ``spec`` unpacked into a new folder of ``parent``."""
    commit = revision(spec)
    if commit is None:
        tree = Path(spec).resolve()
        if not (tree / "pptc" / "__init__.py").is_file():
            raise SystemExit(f"{spec}: neither a source tree (no pptc/__init__.py) nor a git revision")
        link_models(tree)
        return tree, str(tree)
    parent = Path(parent or tempfile.mkdtemp(prefix="pptc-trees-"))
    tree = parent / (name or commit[:7])
    if tree.exists():
        shutil.rmtree(tree)
    tree.mkdir(parents=True)
    archive = subprocess.Popen(["git", "archive", commit], cwd=ROOT, stdout=subprocess.PIPE)
    subprocess.run(["tar", "-x", "-C", str(tree)], stdin=archive.stdout, check=True)
    if archive.wait() != 0:
        raise SystemExit(f"git archive {commit} failed")
    link_models(tree)
    return tree, f"{spec} ({commit[:7]})"


def copy_tree(tree: Path, dest: Path) -> Path:
    """A copy of ``tree`` (links kept as links) without bytecode caches."""
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(tree, dest, symlinks=True, ignore=shutil.ignore_patterns("__pycache__", "*.fmu"))
    return dest


def tree_env(tree: Path, fmu_dir: Path, extract_dir: Path | str | None = None, **extra) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "PPTC_FMU_DIR": str(fmu_dir)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)    # set on this machine: a tree would compile itself at every start
    if extract_dir is not None:
        env["PPTC_EXTRACT_DIR"] = str(extract_dir)
    env.update(extra)
    return env


PROBE = """
import importlib, json, sys
import pptc
print(json.dumps({"pptc": pptc.__file__, "model": importlib.import_module(sys.argv[1]).__file__}))
"""


def check_tree(tree: Path, env: dict) -> None:
    """Fail unless ``pptc`` and the plant package import from ``tree`` with ``env`` and ``cwd=tree``."""
    import json

    model = "pptc.plant" if new_layout(tree) else "plant"
    done = subprocess.run([sys.executable, "-c", PROBE, model], cwd=tree, env=env, capture_output=True, text=True,
                          check=True)
    found = json.loads(done.stdout.strip().splitlines()[-1])
    for key, path in found.items():
        if not Path(path).resolve().is_relative_to(tree.resolve()):
            raise SystemExit(f"{tree}: {key} imports from {path}, not from the tree")


def build(tree: Path, env: dict) -> None:
    subprocess.run([sys.executable, "-m", "pptc.cli", "build", "--quiet"], cwd=tree, env=env, check=True,
                   stdout=subprocess.DEVNULL)


def timed(args: list, cwd: Path, env: dict, quiet: bool = True) -> tuple[float, float]:
    """Run ``args``; ``(wall s, CPU s)`` - CPU: user + system of the process and of the children it
    waited for (``os.wait4``). Fails on a non-zero exit."""
    out = subprocess.DEVNULL if quiet else None
    t0 = time.perf_counter()
    proc = subprocess.Popen(args, cwd=cwd, env=env, stdout=out)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, args))} (in {cwd}) exited with {proc.returncode}")
    return wall, usage.ru_utime + usage.ru_stime


def run_example1(tree: Path, env: dict, out: Path, *extra) -> tuple[float, float, float]:
    """The whole ``pptc run scenarios/example1.toml`` (figures included) in ``tree``:
    ``(wall s, CPU s, the loop's wall_s from summary.json)``."""
    import json

    wall, cpu = timed([sys.executable, "-m", "pptc.cli", "run", "scenarios/example1.toml", "--out", str(out),
                       "--force", "--quiet", *extra], tree, env)
    return wall, cpu, json.loads((out / "summary.json").read_text())["wall_s"]


def ready_tree(spec: str, tmp: Path, key: str) -> tuple[Path, str, dict]:
    """``(tree, label, env)`` of ``spec`` made under ``tmp``, with its own FMU folder and cache folder
    (``XDG_CACHE_HOME``) under ``tmp/key``, checked and its FMUs built (outside any timing)."""
    tree, label = make_tree(spec, tmp / "trees", key)
    env = tree_env(tree, tmp / key / "fmus", XDG_CACHE_HOME=str(tmp / key / "cache"))
    check_tree(tree, env)
    build(tree, env)
    (tmp / key).mkdir(parents=True, exist_ok=True)
    return tree, label, env


MONTE_CARLO_SHORT = {"samples = 10000": "samples = 200", "stop = 10.0": "stop = 0.067"}
"""What cuts the Monte Carlo study short: 200 points over 0.067 s."""


def monte_carlo_study(tree: Path, folder: Path, short: bool) -> Path:
    """The tree's ``study-montecarlo-example2.toml`` (its scenario's path made absolute), or its short
    cut (:data:`MONTE_CARLO_SHORT`), written into ``folder`` as ``long.toml`` or ``short.toml``."""
    text = (tree / "scenarios" / "study-montecarlo-example2.toml").read_text()
    text = text.replace('scenario = "example2.toml"', f'scenario = "{tree / "scenarios" / "example2.toml"}"')
    for old, new in (MONTE_CARLO_SHORT.items() if short else ()):
        if old not in text:
            raise SystemExit(f"the Monte Carlo study of {tree} has no {old!r}: cannot cut it short")
        text = text.replace(old, new)
    path = folder / ("short.toml" if short else "long.toml")
    path.write_text(text)
    return path
