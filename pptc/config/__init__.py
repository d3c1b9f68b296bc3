"""The project's data files: scenarios and studies (TOML), validated as written.

- :mod:`pptc.config.scenario` - a co-simulation: instances, connections, output, analysis loops;
- :mod:`pptc.config.study` - a base scenario and what to vary (grids, Monte-Carlo draws, the step scan);
- :mod:`pptc.config.criteria` - a study's ``[criteria]``: bounds on the metrics, and whether a run meets them;
- :mod:`pptc.config.tomlfile` - reading a TOML file safely and the field checks both use.

Unknown keys are errors; every error is a :class:`pptc.errors.ScenarioError` naming the file,
the key path and the problem, with the closest valid name where one exists.
"""

from .scenario import Analysis, InstanceEntry, Scenario, load_scenario
from .study import Point, Study, load_study

__all__ = ["Analysis", "InstanceEntry", "Scenario", "load_scenario", "Point", "Study", "load_study"]
