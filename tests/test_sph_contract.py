"""SPH passes the estimator contract shared with DTFE, and rejects bad input like DTFE."""
from __future__ import annotations

import numpy as np
import pytest

import dtfe
from dtfe import validate
import sph
from estimator_contract import DensityEstimatorContract, clustered


class TestSPHContract(DensityEstimatorContract):
    # On a lattice the SPH sum is a quadrature of int W = 1 with nodes at the lattice spacing;
    # with N_nb = 50 (h = 1.14 spacing in 3D, 2.0 in 2D) its error is 3.5e-3 (3D) and 4e-5
    # (2D), whatever the lattice size (it depends only on h / spacing). Bound: 5e-3.
    lattice_rtol = 5e-3
    # h is converged to a constraint residual of 1e-13 from a starting point that depends on
    # the order (the Morton curve of the shifted set); rho follows h to ~1e-13
    invariance_rtol = 1e-12

    def estimate(self, positions, masses, box):
        return sph.density(positions, masses, n_neighbours=50, box=box)[0]


class TestSPHSymmetrizedContract(TestSPHContract):
    def estimate(self, positions, masses, box):
        return sph.density(positions, masses, n_neighbours=50, box=box, symmetrized=True)[0]


def test_h_and_f_order_and_seam_independent():
    rng = np.random.default_rng(3)
    x = clustered(1200, rng)
    m = rng.uniform(0.5, 1.5, len(x))
    ref = sph.estimate(x, m, box=1.0)
    p = rng.permutation(len(x))
    est = sph.estimate(x[p], m[p], box=1.0)
    for a in ("h", "f", "rho"):
        np.testing.assert_allclose(getattr(est, a), getattr(ref, a)[p], rtol=1e-12)
    # the gather lists hold the same pairs of particles
    nb, rb = est.neighbours, ref.neighbours
    ours = np.sort(p[nb.owners()] * len(x) + p[nb.indices])
    np.testing.assert_array_equal(ours, np.sort(rb.owners() * len(x) + rb.indices))
    shifted = np.mod(x + np.array([0.5, 0.25, 0.93]), 1.0)
    est = sph.estimate(shifted, m, box=1.0)
    for a in ("h", "f", "rho"):
        np.testing.assert_allclose(getattr(est, a), getattr(ref, a), rtol=1e-12)


@pytest.mark.parametrize("case", ["duplicate", "nan", "inf", "outside", "mass", "zero mass",
                                  "flat"])
def test_same_messages_as_dtfe(case):
    rng = np.random.default_rng(2)
    x = rng.random((300, 3))
    m = np.ones(300)
    if case == "duplicate":
        x[17] = x[203]
        x[40] = x[41]
    elif case == "nan":
        x[42, 1] = np.nan
    elif case == "inf":
        x[5, 2] = np.inf
    elif case == "outside":
        x[99, 0] = 1.25
    elif case == "mass":
        m[7] = -1.0
    elif case == "zero mass":
        m[[8, 9]] = 0.0
    else:
        x[:, 2] = 0.5
    with pytest.raises(ValueError) as ours:
        sph.density(x, m, box=1.0)
    with pytest.raises(ValueError) as theirs:
        dtfe.density(x, m, box=1.0)
    if case == "duplicate":
        # both find duplicates with dtfe.validate.check_distinct, before any tree or tessellation
        with pytest.raises(ValueError) as reference:
            validate.raise_duplicates([(17, 203), (40, 41)])
        assert str(ours.value) == str(reference.value)
    assert str(ours.value) == str(theirs.value)
