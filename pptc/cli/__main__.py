"""``python -m pptc.cli``: the ``pptc`` command."""

from .process import command

command()
