"""One contract every density estimator passes (dtfe and sph alike).

A test class inherits ``DensityEstimatorContract`` and defines ``estimate(positions, masses,
box)`` returning the density at the particles, plus the tolerances its method justifies.
"""
from __future__ import annotations

import numpy as np
import pytest


def lattice(n_side, ndim, box=1.0):
    """Cell-centred cubic lattice of n_side^ndim points in [0, box)^ndim."""
    g = np.stack(np.meshgrid(*[np.arange(n_side)] * ndim, indexing="ij"), -1).reshape(-1, ndim)
    return (g + 0.5) * box / n_side


def clustered(n, rng, ndim=3):
    """Half uniform background, half in 12 Gaussian clumps of width 0.02 (periodic unit box)."""
    c = rng.random((12, ndim))
    nb = n // 2
    x = np.vstack([rng.random((n - nb, ndim)),
                   c[rng.integers(0, 12, nb)] + 0.02 * rng.standard_normal((nb, ndim))])
    return np.mod(x, 1.0)


class DensityEstimatorContract:
    """Properties that hold for any density estimator of this project."""

    #: relative error allowed on a periodic lattice of equal masses (exact density = 1)
    lattice_rtol: float
    #: relative agreement for reordering or shifting the set (round-off of the method)
    invariance_rtol: float = 1e-9

    def estimate(self, positions, masses, box):  # pragma: no cover - defined by subclasses
        raise NotImplementedError

    @pytest.mark.parametrize("ndim", [2, 3])
    def test_lattice_density(self, ndim):
        n_side = 24 if ndim == 2 else 10
        x = lattice(n_side, ndim)
        m = np.full(len(x), 1.0 / len(x))
        rho = self.estimate(x, m, 1.0)
        # a regular lattice of unit total mass in a unit box has density exactly 1
        assert np.abs(rho - 1.0).max() < self.lattice_rtol

    def test_order_and_seam_independence(self):
        rng = np.random.default_rng(11)
        x = clustered(1500, rng)
        m = 0.5 + rng.random(len(x))
        rho = self.estimate(x, m, 1.0)
        p = rng.permutation(len(x))
        assert np.allclose(self.estimate(x[p], m[p], 1.0), rho[p], rtol=self.invariance_rtol, atol=0)
        shifted = np.mod(x + np.array([0.37, 0.81, 0.52]), 1.0)
        assert np.allclose(self.estimate(shifted, m, 1.0), rho, rtol=self.invariance_rtol, atol=0)

    def test_masses_honoured(self):
        rng = np.random.default_rng(5)
        x = rng.random((800, 3))
        m = np.ones(len(x))
        rho1 = self.estimate(x, m, 1.0)
        # density is linear in the masses: scaling every mass scales every density
        assert np.allclose(self.estimate(x, 3.0 * m, 1.0), 3.0 * rho1, rtol=1e-12)

    @pytest.mark.parametrize("case", ["duplicate", "nan", "outside", "mass"])
    def test_bad_input_names_indices(self, case):
        rng = np.random.default_rng(2)
        x = rng.random((300, 3))
        m = np.ones(300)
        if case == "duplicate":
            x[17] = x[203]
        elif case == "nan":
            x[42, 1] = np.nan
        elif case == "outside":
            x[99, 0] = 1.25
        else:
            m[7] = -1.0
        expect = {"duplicate": "203", "nan": "42", "outside": "99", "mass": "7"}[case]
        with pytest.raises(ValueError, match=expect):
            self.estimate(x, m, 1.0)
