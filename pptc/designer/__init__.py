"""A starting design for a plant description: ``pptc design PLANT.toml --out SCENARIO.toml``.

:func:`pptc.designer.search.design` builds the candidates of the rule (:mod:`pptc.designer.rule`),
runs each on the nominal plant and on draws of its hysteresis on the batch engine, picks the one
that holds best, and :mod:`pptc.designer.scenario_text` writes it as a runnable scenario.
docs/design.md says how the rule was found and where it fails.
"""

from .rule import Candidate, candidates, known_design
from .search import DesignResult, design

__all__ = ["Candidate", "candidates", "known_design", "DesignResult", "design"]
