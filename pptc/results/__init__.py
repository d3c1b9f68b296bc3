"""What a run leaves behind: results.csv, summary.json, provenance, and reading them back.

- :mod:`pptc.results.writer` - ``results.csv`` streamed as the run goes, never torn, and the
  columns kept in memory for the figures (:mod:`pptc.results.rowformat` formats the rows);
- :mod:`pptc.results.metrics` - the loop metrics, streamed in constant memory;
- :mod:`pptc.results.summary` - ``summary.json``, the terminal summary and the study columns;
- :mod:`pptc.results.provenance` - ``scenario.toml`` (the scenario as run) and ``provenance.json``;
- :mod:`pptc.results.runfolder` - a run folder as a :class:`RunResult` (:func:`load_run`).
"""

from .runfolder import RunResult, load_run, read_results

__all__ = ["RunResult", "load_run", "read_results"]
