"""Self-gravity and static potentials (seed ch. 2.2; reference sheet section 1).

A library that knows nothing of the time loop (like hydro.ism):

- ``softening``   the cubic-spline (Hernquist & Katz) softened force and potential kernels
- ``direct``      O(N^2) direct summation, the reference
- ``potentials``  static haloes: NFW, CoredGaussian, Tabulated, Plummer, Hernquist
"""
from .direct import direct
from .potentials import NFW, CoredGaussian, Hernquist, Plummer, SphericalPotential, Tabulated
from .softening import force_factor, potential_factor, self_potential

__all__ = ["direct", "NFW", "CoredGaussian", "Tabulated", "Plummer", "Hernquist",
           "SphericalPotential", "force_factor", "potential_factor", "self_potential"]
