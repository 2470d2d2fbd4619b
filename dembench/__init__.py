"""dembench: 2D discrete-element experiments on pentagon specimens.

The library is plain Python over numpy arrays and numba kernels; Hydra lives only
in ``experiments/`` and ``conf/``.
"""

__version__ = "0.1.0"
