"""Thin pythonfmu adapters over :mod:`plant` and :mod:`controller`, and the built FMUs.

- :mod:`fmus.plant_fmu` - plant FMU (one per plant model);
- :mod:`fmus.controller_fmu` - MTN-PPTC controller FMU (one per order n);
- :mod:`fmus.support` - what both adapters share (units, model structure, failure reporting).

The FMUs are built by ``pptc build`` (:mod:`pptc.build`): each ships its adapter,
its numerical package and the support module under names unique to their
content, so that FMUs in one Python interpreter never run each other's code.
"""
