"""Design studies (``pptc sweep``): many independent co-simulations of a base scenario.

- :mod:`pptc.studies.engine` - the points of a study run by a local pool of worker processes
  or on a Dask cluster; the table and figures; the safe-step scan (``--find-max-step``);
- :mod:`pptc.studies.worker` - a worker process that runs many points one after the other.
"""
