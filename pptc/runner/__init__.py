"""Running a scenario: the FMUs prepared, the co-simulation stepped, its results written.

:mod:`pptc.runner.execute` - :func:`prepare_run` (build what is missing, check the scenario
against the FMUs) and :func:`run_scenario` (co-simulate into a run folder).
"""

from .execute import GRACE_S, PreparedRun, RunOutcome, choose_out_dir, prepare_run, release, resolve_fmus, run_scenario

__all__ = ["GRACE_S", "PreparedRun", "RunOutcome", "choose_out_dir", "prepare_run", "release", "resolve_fmus",
           "run_scenario"]
