"""The summary of a run: what ``summary.json`` holds, the terminal summary and the sweep's columns.

One definition for all three: :data:`LOOP_METRICS` are the per-loop metrics (computed by
:class:`pptc.results.metrics.LoopMetrics`; the first loop's are repeated at the top level),
:class:`RunSummary` is summary.json (:meth:`RunSummary.as_dict`) and the terminal summary
(:meth:`RunSummary.text`), and :data:`SWEEP_COLUMNS` are the columns ``pptc sweep`` takes from
each point's summary.json. :data:`pptc.errors.EXIT_CODES` maps each status to the exit code of ``pptc run``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import EXIT_CODES, EXIT_USAGE
from .files import write_file

__all__ = ["RunSummary", "LOOP_METRICS", "STREAMED_METRICS", "SWEEP_COLUMNS", "STATUSES", "write_json_atomic",
           "text_summary", "sweep_values"]

STATUSES = tuple(EXIT_CODES)

STREAMED_METRICS = ("max_bound_ratio", "rms_e1_last_10s", "max_abs_v", "max_abs_aleph", "v_total_variation_per_s",
                    "v_dominant_frequency_hz", "max_abs_v_applied", "saturated_fraction")
"""The metrics :class:`pptc.results.metrics.LoopMetrics` computes."""

LOOP_METRICS = ("max_bound_ratio", "rms_e1_last_10s", "max_abs_v", "max_abs_aleph", "violation_time",
                "v_total_variation_per_s", "v_dominant_frequency_hz", "max_abs_v_applied", "saturated_fraction")
"""Per analysis loop, in summary.json's order (``violation_time`` comes from the run's end)."""

SWEEP_COLUMNS = ("status", "message", "exit_code", "t_end", "steps", "wall_s") + LOOP_METRICS
"""The columns of points.csv taken from each point's summary.json."""


def _finite_or_none(value):
    return value if isinstance(value, (int, float)) and math.isfinite(value) else None


@dataclass
class RunSummary:
    """What a run reports; :meth:`as_dict` is summary.json."""

    scenario: str
    source: str
    experiment: dict
    status: str = "ok"
    message: str = ""
    t_end: float | None = None
    steps: int = 0
    wall_s: float = 0.0
    loops: dict = field(default_factory=dict)          # label -> {metric: value}, LOOP_METRICS
    failed_instance: str | None = None
    failed_call: str | None = None
    failed_at_initialization: bool = False
    fmu_messages: list = field(default_factory=list)
    fmus: dict = field(default_factory=dict)
    rows: int = 0
    figures: list = field(default_factory=list)
    non_finite: dict = field(default_factory=dict)     # recorded variable -> first time it was NaN or inf
    warnings: list = field(default_factory=list)       # lines: inputs left unconnected (pptc.runner.checks)
    extra: dict = field(default_factory=dict)          # figures_error, write_error, time_limit_s ...

    @property
    def exit_code(self) -> int:
        return EXIT_USAGE if self.failed_at_initialization else EXIT_CODES[self.status]

    def set_loop(self, label: str, metrics: dict) -> None:
        """A loop's metrics (non-finite values become None: JSON has no NaN; see ``non_finite``)."""
        self.loops[label] = {k: (metrics.get(k) if k == "violation_time" else _finite_or_none(metrics.get(k)))
                             for k in LOOP_METRICS}

    def as_dict(self) -> dict:
        first: dict = next(iter(self.loops.values()), {})
        out: dict = {"scenario": self.scenario, "source": self.source, "status": self.status, "message": self.message,
               "t_end": self.t_end, "steps": self.steps, "wall_s": self.wall_s}
        for k in LOOP_METRICS:
            out[k] = first.get(k)
        out["violation_time"] = next((m["violation_time"] for m in self.loops.values() if m["violation_time"]),
                                     None)
        out.update({"loops": self.loops, "experiment": self.experiment, "failed_instance": self.failed_instance,
                    "failed_call": self.failed_call, "failed_at_initialization": self.failed_at_initialization,
                    "fmu_messages": self.fmu_messages, "fmus": self.fmus, "results": "results.csv",
                    "rows": self.rows, "figures": self.figures, "non_finite": self.non_finite,
                    "warnings": self.warnings})
        out.update(self.extra)
        return out

    def write(self, out_dir: Path) -> None:
        """summary.json, atomically (OSError goes to the caller)."""
        write_json_atomic(Path(out_dir) / "summary.json", self.as_dict())

    def text(self, out_dir) -> str:
        """A one-screen summary of the run."""
        return text_summary(self.as_dict(), out_dir)


def text_summary(s: dict, out_dir) -> str:
    """The terminal summary of a summary.json dict."""
    e = s["experiment"]
    lines = [f"pptc run {s['scenario']}: {s['status']}"
             f"  ({s['steps']} steps, t = {e['start']:g}..{s['t_end'] if s['t_end'] is not None else e['start']:g} s,"
             f" h = {e['step']:g}, {e['order']}, {s['wall_s']:.2f} s)"]
    if s["message"]:
        message, _, hint = " ".join(s["message"].split()).partition("; hint: ")
        lines += [f"  {message}"] + ([f"  hint: {hint}"] if hint else [])

    def fmt(v, spec):
        return "-" if v is None else format(v, spec)

    window = min(10.0, (s["t_end"] if s["t_end"] is not None else e["start"]) - e["start"])   # the RMS window
    for label, m in s["loops"].items():
        lines.append(f"  {label}: max |e1|/edge {fmt(m['max_bound_ratio'], '.3f')}, RMS e1 last {window:.4g} s "
                     f"{fmt(m['rms_e1_last_10s'], '.3g')}, max |v| {fmt(m['max_abs_v'], '.4g')}, max |aleph| "
                     f"{fmt(m['max_abs_aleph'], '.4g')}")
        freq = m["v_dominant_frequency_hz"]
        lines.append(f"  {' ' * len(label)}  v: total variation {fmt(m['v_total_variation_per_s'], '.4g')} /s, "
                     + ("no dominant frequency" if freq is None else f"dominant frequency {freq:.3g} Hz")
                     + (f"; bound violated at t = {m['violation_time']:.9g} s" if m["violation_time"] else ""))
        lines += _actuator_line(label, m)
    if s.get("non_finite"):
        lines.append("  non-finite values recorded: " + ", ".join(f"{k} (first at t = {t:.9g} s)"
                                                               for k, t in s["non_finite"].items()))
    lines.append(f"  written to {out_dir}/: results.csv ({s['rows']} rows), summary.json"
                 + (f", {len(s['figures'])} figures" if s["figures"] else ""))
    return "\n".join(lines)


SATURATION_NOTE = 0.01
"""Share of points at an actuator limit above which the terminal summary says so."""


def _actuator_line(label: str, m: dict) -> list[str]:
    """One line when the actuator spent more than :data:`SATURATION_NOTE` of the points at a limit."""
    share = m.get("saturated_fraction")
    if share is None or not share > SATURATION_NOTE:
        return []
    applied = m.get("max_abs_v_applied")
    return [f"  {' ' * len(label)}  actuator at a limit (range or rate) at {100 * share:.3g} % of the points: "
            f"max |v| applied {'-' if applied is None else format(applied, '.4g')} against "
            f"{'-' if m.get('max_abs_v') is None else format(m['max_abs_v'], '.4g')} commanded"]


def sweep_values(summary: dict) -> dict:
    """The :data:`SWEEP_COLUMNS` of a point's summary.json (missing ones None)."""
    return {k: summary.get(k) for k in SWEEP_COLUMNS}


def write_json_atomic(path: Path | str, data: dict) -> None:
    """Write JSON as a new file renamed over ``path`` (:func:`pptc.results.files.write_file`: never
    through a link)."""
    write_file(Path(path), json.dumps(data, indent=2, allow_nan=False, default=_json_default) + "\n")


def _json_default(value):
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {value!r}")
