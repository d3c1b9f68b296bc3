"""The version of pptc-fmu (one place: the package, its FMUs' metadata and provenance read it)."""

__version__ = "0.1.0"
