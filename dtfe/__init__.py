"""dtfe: the Delaunay Tessellation Field Estimator (Schaap & van de Weygaert 2000; seed ch. 7.2.2).

Standalone: knows nothing of the hydro core.

    >>> import numpy as np, dtfe
    >>> x = np.random.default_rng(1).random((4096, 3))
    >>> rho = dtfe.density(x, np.full(4096, 1 / 4096), box=1.0)   # periodic unit box
    >>> tess = dtfe.Tessellation(x, box=1.0)
    >>> img, extent = tess.slice(rho, axis=2, at=0.5, resolution=(200, 200))
"""
from .backends import BACKENDS, cgal_available, tetgen_available
from .mesh import XdmfSeriesWriter, read_xdmf_series, to_meshio, write_vtu
from .tessellation import Tessellation, density

__all__ = ["Tessellation", "density", "BACKENDS", "cgal_available", "tetgen_available", "to_meshio", "write_vtu",
           "XdmfSeriesWriter", "read_xdmf_series"]
