"""Running a scenario: the FMUs prepared, the co-simulation stepped, its results written.

- :mod:`pptc.runner.prepare` - :func:`prepare_run`: build what is missing, check the scenario
  against its FMUs (nothing written yet);
- :mod:`pptc.runner.outdir` - :func:`choose_out_dir`: the run folder, checked and locked;
- :mod:`pptc.runner.execute` - :func:`run_scenario`: co-simulate into the run folder;
- :mod:`pptc.runner.observer` - what happens at every communication point;
- :mod:`pptc.runner.stopping` - Ctrl-C, SIGTERM and the time limit, without signal handlers;
- :mod:`pptc.runner.outcome` - the status, the summary, summary.json.
"""

from .execute import run_in_folder, run_scenario
from .outcome import RunOutcome
from .outdir import choose_out_dir, release
from .prepare import PreparedRun, prepare_run, resolve_fmus
from .stopping import GRACE_S

__all__ = ["run_scenario", "run_in_folder", "RunOutcome", "choose_out_dir", "release", "PreparedRun", "prepare_run", "resolve_fmus",
           "GRACE_S"]
