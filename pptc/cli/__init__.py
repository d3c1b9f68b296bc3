"""The ``pptc`` command line (a leaf: nothing in pptc imports it).

- :mod:`pptc.cli.app` - the parser and :func:`main` (one command in this process);
- one module per command, each with ``register(subparsers)``: :mod:`~pptc.cli.run`,
  :mod:`~pptc.cli.sweep`, :mod:`~pptc.cli.build`, :mod:`~pptc.cli.inspect`,
  :mod:`~pptc.cli.plot` (``plot`` and ``compare``), :mod:`~pptc.cli.export` (``export-ssp``,
  ``export-container``);
- :mod:`pptc.cli.process` - what the command does to its process (signals, streams, exit) and the
  console script :func:`pptc.cli.process.command`, which holds SIGINT and SIGTERM back while the
  commands' modules load.

``main`` is loaded on first use, so that importing :mod:`pptc.cli.process` loads nothing else.
"""

__all__ = ["main"]


def __getattr__(name):
    if name == "main":
        from .app import main

        return main
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
