"""``python -m pptc.cli``: the ``pptc`` command."""

from .app import entry

entry()
