"""``python -m pptc.cli``: the ``pptc`` command."""

from .main import entry

entry()
