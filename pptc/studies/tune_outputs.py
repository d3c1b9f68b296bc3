"""What ``pptc tune`` writes into its folder: the tuned scenario, the designs, the check study, tune.json.

- ``tuned.toml``: the base scenario with the tuning's ``[run]`` (stop, step, order, decimation:
  what was tuned and checked is what it runs), its ``[run.parameters]`` and the best design's values
  set, runnable as it is with ``pptc run``; its
  first lines say where it comes from (the tuning file, its seed, the best value, the versions);
- ``designs.csv``: every design evaluated, in order (generation, values, objective, holds, why not);
  ``best.csv``: the ten best designs that hold, best first;
- ``check.toml``: a study that runs ``tuned.toml`` on the tuning's draws (the same ``[[montecarlo]]``
  block) with its ``[criteria]``, on the FMU engine: the final check; ``fresh.toml`` the same on fresh
  draws (another seed) from the same ranges.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..fmubuild import BUILTIN_NAMES
from ..config.scenario import load_scenario
from ..results.files import write_file
from ..results.provenance import scenario_toml, toml_key, toml_value, versions

__all__ = ["write_tuned_scenario", "write_designs", "write_check_study", "BEST_ROWS"]

BEST_ROWS = 10
"""Rows of ``best.csv``."""


def write_tuned_scenario(ctx, result, out_dir: Path, command: str) -> Path:
    """``tuned.toml``: the base scenario with the best design (module docstring)."""
    tune = ctx.tune
    study = tune.study
    scenario = load_scenario(study.scenario_path, BUILTIN_NAMES).with_overrides(
        step=study.step, stop=study.stop, order=study.order, decimation=study.decimation)
    scenario = scenario.with_parameters({**tune.study.parameters, **result.best.values}, label=str(tune.source))
    body = scenario_toml(scenario).split("\n", 2)[2]        # without its own two header lines
    header = [f"# Tuned by pptc {versions()['pptc']}: {command}",
              f"# tuning file {tune.source} (seed {tune.seed}), from {ctx.tune.study.scenario_path}",
              f"# best value {result.best.objective:.6g} after {result.evaluations} designs in {result.generations} "
              f"generations ({result.stopped}); tuned: " +
              ", ".join(f"{k} = {v:.6g}" for k, v in result.best.values.items())]
    return write_file(Path(out_dir) / "tuned.toml", "\n".join(header) + "\n" + body)


def _csv(rows: list[list]) -> str:
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerows(rows)
    return text.getvalue()


def write_designs(out_dir: Path, result, names: list[str], objective: dict) -> list[Path]:
    """``designs.csv`` (every design) and ``best.csv`` (the best that hold)."""
    metrics = list(objective)
    head = ["generation"] + names + ["objective", "holds", "failed_draws", "held_fraction"] + \
        [f"mean {m}" for m in metrics] + ["worst max_bound_ratio", "reason"]

    def row(generation, value):
        return [generation] + [repr(value.values[n]) for n in names] + \
            [repr(value.objective), value.holds, value.failed_draws, round(value.held_fraction, 6)] + \
            [repr(value.metrics.get(m)) if value.metrics.get(m) is not None else "" for m in metrics] + \
            [repr(value.worst.get("max_bound_ratio")) if value.worst.get("max_bound_ratio") is not None else "",
             value.reason]
    rows = [row(g, v) for g, v in result.history]
    best, seen = [], set()
    for g, v in sorted((gv for gv in result.history if gv[1].holds), key=lambda gv: gv[1].objective):
        key = tuple(v.values[n] for n in names)
        if key not in seen:
            seen.add(key)
            best.append(row(g, v))
        if len(best) == BEST_ROWS:
            break
    return [write_file(Path(out_dir) / "designs.csv", _csv([head] + rows)),
            write_file(Path(out_dir) / "best.csv", _csv([head] + best))]


def write_check_study(ctx, out_dir: Path, name: str, seed: int | None = None, samples: int | None = None) -> Path:
    """A study file ``<name>.toml`` running ``tuned.toml`` on the tuning's draws (or fresh ones, ``seed``;
    ``samples`` of them instead of the tuning's number)."""
    study = ctx.tune.study
    block = study.blocks[0]
    lines = [f"# The check of the tuned design: tuned.toml on the draws of {ctx.tune.source}"
             + ("" if seed is None else f" (fresh draws: seed {seed} instead of {block.seed})"),
             f"name = {toml_value(f'{ctx.tune.name}-{name}')}", 'scenario = "tuned.toml"', "",
             "[run]", f"stop = {toml_value(float(study.stop))}", f"step = {toml_value(float(study.step))}",
             f"order = {toml_value(study.order)}", f"decimation = {study.decimation}"]
    if study.criteria:
        lines += ["", "[criteria]"] + [f"{toml_key(k)} = {toml_value(float(v))}" for k, v in study.criteria.items()]
    lines += ["", "[[montecarlo]]", f"name = {toml_value(block.name)}",
              f"samples = {block.samples if samples is None else min(samples, block.samples)}",
              f"seed = {block.seed if seed is None else seed}"]
    for axis in block.axes:
        lines += ["[[montecarlo.axis]]",
                  f"parameter = {toml_value(axis.parameters[0] if len(axis.parameters) == 1 else list(axis.parameters))}",
                  f"low = {toml_value(float(axis.low))}", f"high = {toml_value(float(axis.high))}",
                  f"relative = {toml_value(axis.relative)}", f"distribution = {toml_value(axis.distribution)}"]
    return write_file(Path(out_dir) / f"{name}.toml", "\n".join(lines) + "\n")
