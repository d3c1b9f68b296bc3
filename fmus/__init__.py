"""Thin FMU adapters over :mod:`pptc.plant`, :mod:`pptc.controller` and :mod:`pptc.reference`.

- :mod:`pptc.fmus.plant_fmu`, :mod:`pptc.fmus.controller_fmu`, :mod:`pptc.fmus.reference_fmu` - the adapters:
  each names its variables once (:mod:`pptc.fmus.core`), without an FMI version;
- :mod:`pptc.fmus.core` - the interface description, the failure policy, what both FMI layers share;
- :mod:`pptc.fmus.fmi2_layer` and :mod:`pptc.fmus.fmi2_script` - the FMI 2.0 layer (pythonfmu) and the
  script an FMI 2.0 FMU ships; :mod:`pptc.fmus.fmi3_layer`, :mod:`pptc.fmus.fmi3_script` for FMI 3.0.

Installed as ``pptc.fmus``. The FMUs are built by ``pptc build`` (:mod:`pptc.fmubuild`): each ships
its adapter, its model package, the core and its layer under names unique to their content, so
that FMUs in one Python interpreter never run each other's code.
"""
