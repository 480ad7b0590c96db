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
    #: relative agreement of rho k^D for lengths scaled by k: k x is rounded to 1.1e-16 of the
    #: unit extent per coordinate, against separations down to ~1e-3 in the clumps of
    #: ``clustered``, so volumes (DTFE) and kernel sums (SPH) move by ~1e-13; measured up to
    #: 1.4e-13 (DTFE, 2D) and 4.4e-14 (SPH)
    scaling_rtol: float = 1e-12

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

    @pytest.mark.parametrize("ndim", [2, 3])
    def test_order_and_seam_independence(self, ndim):
        rng = np.random.default_rng(11)
        x = clustered(1500, rng, ndim)
        m = 0.5 + rng.random(len(x))
        rho = self.estimate(x, m, 1.0)
        p = rng.permutation(len(x))
        assert np.allclose(self.estimate(x[p], m[p], 1.0), rho[p], rtol=self.invariance_rtol, atol=0)
        # a periodic translation moves the seam through the set
        shifted = np.mod(x + np.array([0.37, 0.81, 0.52])[:ndim], 1.0)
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

    # ------------------------------------------------------------------ issue 10
    # Translation. x + s is rounded to the float64 grid at s: with s up to 1e6 extents only
    # ~1e-10 of the extent is left in each coordinate, so densities of x + s and of x differ
    # by that input rounding (CGAL, an exact-predicate tessellation, differs by 5e-9 at 1e6).
    # The estimator's own invariance is tested on exact translates instead: the rounded points
    # y = (x + s) - s (exact, by Sterbenz's lemma, since 0 <= x <= 1 << s) against y + s,
    # which is x + s itself. Both sets have identical separations, so an estimator that works
    # with separations only gives the same densities to round-off (measured: bit-identical).
    @pytest.mark.parametrize("ndim", [2, 3])
    @pytest.mark.parametrize("offset", [1e4, 1e5, 1e6])
    def test_open_translation_invariance(self, ndim, offset):
        rng = np.random.default_rng(21)
        x = rng.random((2000, ndim))
        m = 0.5 + rng.random(len(x))
        shift = offset * np.array([1.0, -0.7, 0.3][:ndim])     # extent of the set: 1
        moved = x + shift
        rounded = moved - shift
        a, b = self.estimate(moved, m, None), self.estimate(rounded, m, None)
        assert (np.isnan(a) == np.isnan(b)).all()
        ok = ~np.isnan(b)
        assert ok.sum() > 0.8 * len(x)
        assert np.allclose(a[ok], b[ok], rtol=self.invariance_rtol, atol=0)

    @pytest.mark.parametrize("ndim", [2, 3])
    @pytest.mark.parametrize("k", [1e-6, 1e6])
    def test_scaling(self, ndim, k):
        """Lengths scaled by k (box and positions together): rho scales by k^-D exactly, up
        to the rounding of k x (1e-16 relative per coordinate)."""
        rng = np.random.default_rng(22)
        x = clustered(1500, rng, ndim)
        m = 0.5 + rng.random(len(x))
        for box in (1.0, None):
            ref = self.estimate(x, m, box)
            big = self.estimate(np.mod(k * x, k), m, None if box is None else k * box)
            ok = ~np.isnan(ref)
            assert (np.isnan(big) == ~ok).all()
            assert np.allclose(big[ok] * k ** ndim, ref[ok], rtol=self.scaling_rtol, atol=0)

    @pytest.mark.parametrize("ndim", [2, 3])
    def test_no_false_duplicates_far_from_origin(self, ndim):
        """Particles 0.02 apart at 1e5 (3D) or 1e4 (2D) extents from the origin were reported
        as duplicates by the Qhull backend (issue 10); an exact duplicate there still is."""
        rng = np.random.default_rng(23)
        x = rng.random((2000, ndim)) + 1e6
        m = np.ones(len(x))
        assert np.isfinite(self.estimate(x, m, None)).sum() > 0.8 * len(x)
        x[17] = x[203]
        with pytest.raises(ValueError, match=r"particles \[17, 203\] have duplicate positions"):
            self.estimate(x, m, None)

    @pytest.mark.parametrize("case", ["plane", "plane periodic", "diagonal periodic", "line 2d",
                                      "line 2d periodic", "line 3d", "tilted plane"])
    def test_flat_set_refused(self, case):
        """A set spanning fewer than D dimensions has no D-dimensional density: the same
        ValueError from every estimator, before any tessellation or tree."""
        rng = np.random.default_rng(24)
        n = 400
        box = 1.0 if "periodic" in case else None
        if case.startswith("plane"):
            x = rng.random((n, 3))
            x[:, 2] = 0.5
        elif case == "diagonal periodic":      # x = y: one plane of the torus
            x = rng.random((n, 3))
            x[:, 1] = x[:, 0]
        elif case.startswith("line 2d"):
            x = rng.random((n, 2))
            x[:, 1] = 0.25
        elif case == "line 3d":
            x = np.outer(rng.random(n), [0.3, -1.0, 2.0]) + 1e6
        else:                                  # a plane through the origin, rotated
            q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
            x = np.column_stack([rng.random((n, 2)), np.zeros(n)]) @ q.T
        D = x.shape[1]
        r = 1 if "line" in case else 2
        with pytest.raises(ValueError, match=f"positions span only {r} of {D} dimensions") as e:
            self.estimate(x, np.ones(n), box)
        assert "\n" not in str(e.value)
        with pytest.raises(ValueError) as shared:
            from dtfe import validate
            validate.check_full_dimensional(x, None if box is None else np.full(D, box))
        assert str(e.value) == str(shared.value)
