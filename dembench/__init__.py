"""dembench: 2D discrete-element experiments on pentagon specimens.

The library is plain Python over numpy arrays and numba kernels; Hydra lives only
in ``experiments/`` and ``conf/``.
"""

__version__ = "0.1.0"


def open_run(path):
    """A run directory's global, local and trajectory data as one lazy xarray DataTree.

    See :func:`dembench.measure.analysis.open_run`.
    """
    from .measure.analysis import open_run as _open_run

    return _open_run(path)


def open_experiment(path):
    """An experiment's combined dataset (``combined.nc`` or its folder) as an xarray Dataset.

    See :func:`dembench.io.combine.open_experiment` and docs/experiments.md.
    """
    from .io.combine import open_experiment as _open_experiment

    return _open_experiment(path)
