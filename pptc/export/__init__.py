"""A scenario for other FMI tools: an SSP archive, a container FMU, and running them there.

- :mod:`pptc.export.ssp` - ``pptc export-ssp``: SystemStructure.ssd + resources/*.fmu;
- :mod:`pptc.export.container` - ``pptc export-container``: the closed loop as one FMU;
- :mod:`pptc.export.dropin` - running an archive in libcosim, Ecos and fmpy (tests, benchmarks).
"""
