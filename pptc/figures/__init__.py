"""Figures: a run's (in the manner of the paper's Figures 3-11), a study's, and runs compared.

- :mod:`pptc.figures.run_figures` - :func:`write_figures`, one PNG (SVG, PDF) per figure of a run;
- :mod:`pptc.figures.drawing_child` - the child process that draws them while the run goes on;
- :mod:`pptc.figures.replot` - ``pptc plot``: a run folder's figures again;
- :mod:`pptc.figures.compare` - ``pptc compare``: several runs overlaid, their metrics side by side;
- :mod:`pptc.figures.study_figures` - a study's funnel maps and the ratio distribution;
- :mod:`pptc.figures.mpl` - matplotlib figures without pyplot (no process-wide backend switch).
"""

from .run_figures import FIGURES, FORMATS, write_figures

__all__ = ["FIGURES", "FORMATS", "write_figures"]
