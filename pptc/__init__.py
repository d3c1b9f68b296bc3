"""pptc-fmu: co-simulation of the MTN-PPTC controller and a hysteretic plant.

Subpackages:

- :mod:`pptc.oracle` - in-process reference simulators (continuous-time ODE and
  sampled-data loop) built directly on :mod:`plant` and :mod:`controller`.
"""

__version__ = "0.1.0"
