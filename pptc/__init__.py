"""pptc-fmu: co-simulation of the MTN-PPTC controller and a hysteretic plant.

- :func:`pptc.run` - run a scenario in this process and get its results as numpy arrays
  (:func:`pptc.api.run`; ``pptc.run`` is also the module :mod:`pptc.run`, which it calls);
- :func:`pptc.load_run` - a run folder written before, as the same result object.

Subpackages:

- :mod:`pptc.oracle` - in-process reference simulators (continuous-time ODE and
  sampled-data loop) built directly on :mod:`plant` and :mod:`controller`.
"""

import sys as _sys
import types as _types

__version__ = "0.1.0"


class _CallableModule(_types.ModuleType):
    """The module :mod:`pptc.run`, callable as :func:`pptc.api.run`."""

    def __call__(self, *args, **kwargs):
        from .api import run

        return run(*args, **kwargs)


class _Package(_types.ModuleType):
    # ``pptc.run`` names both the module pptc/run.py and the API function. A data descriptor on
    # the package's class wins over the attribute the import system sets when the submodule is
    # loaded, and importing the module only when it is first asked for keeps ``import pptc`` light.
    @property
    def run(self):
        import importlib

        module = importlib.import_module(".run", __name__)
        if not isinstance(module, _CallableModule):
            module.__class__ = _CallableModule
        return module

    @run.setter
    def run(self, module):          # the import system's setattr(pptc, "run", <module pptc.run>)
        pass

    @property
    def load_run(self):
        from .api import load_run

        return load_run


_sys.modules[__name__].__class__ = _Package
