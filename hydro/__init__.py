"""hydro: the Lagrangian particle-hydrodynamics core, ISM physics, scenes, I/O and CLI.

Depends on the standalone estimator packages ``dtfe`` and ``sph`` (never the other way).
"""
__version__ = "0.1.0"
