"""Design-space exploration of the device (issue 17): a space of model parameters with bounds, objectives from the
workspace and statics analyses, sweeps and multi-objective optimisation on Dask, results in Parquet.

Row 4 of the layers (beside ``experiments`` and ``device``): imports ``workspace``, ``mechanism`` and ``model``.
"""

__all__: list[str] = []  # the public names live in the submodules listed above; nothing is imported here
