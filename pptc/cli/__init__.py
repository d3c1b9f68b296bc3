"""The ``pptc`` command line (a leaf: nothing in pptc imports it).

- :mod:`pptc.cli.app` - the parser, :func:`main` (one command in this process) and :func:`entry`;
- one module per command, each with ``register(subparsers)``: :mod:`~pptc.cli.run`,
  :mod:`~pptc.cli.sweep`, :mod:`~pptc.cli.build`, :mod:`~pptc.cli.inspect`,
  :mod:`~pptc.cli.plot` (``plot`` and ``compare``), :mod:`~pptc.cli.export` (``export-ssp``,
  ``export-container``);
- :mod:`pptc.cli.process` - what the command does to its process (exit, streams).
"""

from .app import entry, main

__all__ = ["main", "entry"]
