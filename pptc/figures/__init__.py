"""Figures: a run's (in the manner of the paper's Figures 3-11), a study's, and runs compared.

- :mod:`pptc.figures.run_figures` - :func:`write_figures`, one PNG (SVG, PDF) per figure of a run;
- :mod:`pptc.figures.drawing_child` - the child process that draws them while the run goes on;
- :mod:`pptc.figures.replot` - ``pptc plot``: a run folder's figures again;
- :mod:`pptc.figures.compare` - ``pptc compare``: several runs overlaid, their metrics side by side;
- :mod:`pptc.figures.study_figures` - a study's funnel maps, the ratio distribution, the Monte-Carlo scatter;
- :mod:`pptc.figures.scan_figure` - a ``--find-max-step`` scan: each step against its ratio and effort;
- :mod:`pptc.figures.mpl` - matplotlib figures without pyplot (no process-wide backend switch).
"""

from .run_figures import FIGURES, FORMATS, write_figures

__all__ = ["FIGURES", "FORMATS", "write_figures"]
