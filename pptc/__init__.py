"""pptc-fmu: co-simulation of the MTN-PPTC controller and a hysteretic plant.

- :func:`pptc.run` - run a scenario in this process and get its results as numpy arrays;
- :func:`pptc.load_run` - a run folder written before, as the same :class:`RunResult`;
- :func:`pptc.sweep`, :func:`pptc.tune` - a study and a tune, as :class:`StudyResult` and
  :class:`TuneResult` (tables as numpy arrays; :func:`pptc.load_study`, :func:`pptc.load_tune` read
  their folders); every result shows itself in Jupyter (``_repr_html_``);
- :class:`PptcError` - the base of every error pptc reports in one line (:mod:`pptc.errors`).

Sub-packages, from the bottom up: the models (:mod:`pptc.plant`, :mod:`pptc.controller`,
:mod:`pptc.reference`) and their FMU adapters (:mod:`pptc.fmus`); :mod:`pptc.master` (FMI only)
and :mod:`pptc.oracle`; :mod:`pptc.config` (scenario and study files) and :mod:`pptc.fmubuild`;
:mod:`pptc.results` and :mod:`pptc.figures`; :mod:`pptc.runner`; :mod:`pptc.studies` and
:mod:`pptc.export`; the API (:mod:`pptc.api`); and the command line (:mod:`pptc.cli`).

Linux x86-64 only (file locks, ``/proc``, signals; pythonfmu's binaries): elsewhere :func:`run` and
the command line refuse to start, in one line, exit code 7 (:func:`pptc.errors.check_platform`).
"""

from .version import __version__  # noqa: E402,F401
__all__ = ["run", "sweep", "tune", "design", "load_run", "load_study", "load_tune", "RunResult", "StudyResult", "TuneResult",
           "PptcError", "__version__"]

from .errors import PptcError  # noqa: E402


_SUBPACKAGES = ("api", "build", "cli", "config", "controller", "designer", "export", "figures", "fmus", "master", "oracle", "plant",
                "reference", "report", "results", "runner", "studies")


def __getattr__(name):
    # the API imports numpy and the run machinery: only when it is asked for (``import pptc`` stays light)
    if name in ("run", "sweep", "tune", "design", "load_run", "load_study", "load_tune", "RunResult", "StudyResult",
                "TuneResult"):
        from . import api

        return getattr(api, name)
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'pptc' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
