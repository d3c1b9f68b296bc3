"""``python -m pptc.cli.worker [--once]``: the program of a study's worker process
(:func:`pptc.studies.worker.serve`), set up as the ``pptc`` command is (:mod:`pptc.cli.process`)."""

import sys

from ..studies.worker import serve
from .process import as_command

if __name__ == "__main__":
    as_command(lambda: serve("--once" in sys.argv[1:]))
