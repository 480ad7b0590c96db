"""The estimator interface of the hydro core.

An estimator turns particle positions and masses into what the one Lagrangian equation of
motion (hydro.forces) needs:

- ``rho``: the density at each particle,
- ``jacobian``: the sparse d rho_j / d x_i (hydro.jacobian.Jacobian),
- ``pairs``: the neighbour pairs on which artificial viscosity acts, each with the separation
  x_i - x_j (minimum image) and an antisymmetric pair vector B_ij that plays the role of
  m_i m_j grad_i Wbar_ij in SPH (seed eq. 3.2),
- ``h``: a resolution length per particle for the Courant condition and the viscosity's mu_ij.

A new estimator is one new ``compute``; the hydro core does not change.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from ..jacobian import Jacobian


@dataclass
class PairSet:
    i: np.ndarray       # (P,) first particle of each pair
    j: np.ndarray       # (P,) second particle (i != j, each unordered pair once)
    dx: np.ndarray      # (P, D) x_i - x_j, minimum image
    vec: np.ndarray     # (P, D) pair vector B_ij = -B_ji (central, pointing from i to j)

    @property
    def n(self) -> int:
        return self.i.size


@dataclass
class DensityResult:
    rho: np.ndarray
    jacobian: Jacobian
    pairs: PairSet
    h: np.ndarray
    info: dict = field(default_factory=dict)
    f: np.ndarray | None = None     # SPH grad-h factors (eq. 2.8), for restarts
    tree: object = None             # sph.tree.Tree of these gas positions (SPH), for effects
                                    # that search near other points (feedback)


class Estimator(ABC):
    """A density estimator for the hydro core (see module docstring)."""

    name: str = "?"
    #: True if rho(x) is a smooth function of the positions (SPH); False if it jumps where
    #: the neighbour structure changes (DTFE: tessellation flips), see hydro.simulation
    smooth: bool = True

    #: True if compute() accepts ``active`` (indices): then only those particles need
    #: correct forces (block time steps), and only they pay
    supports_active = False

    @abstractmethod
    def compute(self, pos, mass, box) -> DensityResult:
        """Density, Jacobian, viscosity pairs and resolution lengths for these particles."""

    #: the neighbour tree (DensityResult.tree) of the last ``densities_at`` call, or None
    last_tree = None

    def densities_at(self, pos, mass, box, idx, dens, mass_before):
        """(rho, h, f) of the gas particles ``idx`` after their masses (or their neighbours')
        changed from ``mass_before`` to ``mass`` at fixed positions (star formation), and the
        estimator's kept state updated to match; ``dens`` holds the densities before. The
        default computes everything anew. Sets ``last_tree``."""
        d = self.compute(pos, mass, box)
        self.last_tree = d.tree
        return d.rho[idx], d.h[idx], None if d.f is None else d.f[idx]

    #: the names restart_fields may write
    restart_names: tuple = ()

    def restart_fields(self) -> dict:
        """Gas fields (name: (N_gas,) array) that the estimator's next call depends on beyond
        the particles, written into every snapshot so that a resumed run continues bit for
        bit (DTFE: the ghost images its tessellation starts from)."""
        return {}

    def restore_fields(self, fields: dict):
        """Take back ``restart_fields`` from a snapshot (names an older snapshot lacks are
        left out of ``fields``)."""

    def reindex(self, src):
        """The gas particles changed (star formation): particle k is now the former ``src[k]``;
        reorder whatever per-particle state the estimator keeps between calls."""

    def describe(self) -> dict:
        """Parameters, for snapshots and logs."""
        return {"estimator": self.name}
