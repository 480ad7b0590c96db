"""Self-gravity and static potentials (seed ch. 2.2; reference sheet section 1).

A library that knows nothing of the time loop (like hydro.ism):

- ``softening``   the cubic-spline (Hernquist & Katz) softened force and potential kernels
- ``direct``      O(N^2) direct summation, the reference
- ``tree``        Barnes-Hut oct-tree with quadrupoles: ``Tree`` (build once, walk many
                  times, e.g. for the active particles of block time steps) and
                  ``accelerations`` (build and walk)
- ``potentials``  static haloes: NFW, CoredGaussian, Tabulated, Plummer, Hernquist

Typical use (code units kpc, Msun, km/s; G defaults to hydro.units.G_CODE)::

    from hydro import gravity
    acc, phi = gravity.accelerations(pos, mass, eps, theta=0.5)        # tree
    acc, phi = gravity.accelerations(pos, mass, eps, alpha=0.005, a_old=acc)  # eq. 2.2
    acc_ref, phi_ref = gravity.direct(pos, mass, eps)                  # O(N^2) reference
    halo = gravity.CoredGaussian(2e7, r_core=2.0, r_cut=20.0)
    a_halo = halo.acceleration(pos)
"""
from .direct import direct
from .potentials import NFW, CoredGaussian, Hernquist, Plummer, SphericalPotential, Tabulated
from .softening import force_factor, potential_factor, self_potential
from .tree import Tree, accelerations

__all__ = ["direct", "accelerations", "Tree", "NFW", "CoredGaussian", "Tabulated", "Plummer",
           "Hernquist",
           "SphericalPotential", "force_factor", "potential_factor", "self_potential"]
