"""Design studies (``pptc sweep``): many independent co-simulations of a base scenario.

- :mod:`pptc.studies.sweep` - :func:`run_study`: every point of a study, its table and figures;
- :mod:`pptc.studies.max_step` - :func:`find_max_step`: the safe communication step, by a scan;
- :mod:`pptc.studies.check` - :func:`check_parameters`: the parameters a study names, against its FMUs;
- :mod:`pptc.studies.points` - a point's typed description, running it, its table row;
- :mod:`pptc.studies.pool` - where the points run: a local pool of workers, or a Dask cluster;
- :mod:`pptc.studies.worker` - the worker processes (their program: ``python -m pptc.cli.worker``).
"""
