"""The Balsara (1995) shear switch of the artificial viscosity (hydro.forces): the
matrix-corrected velocity gradient on each estimator's pairs, the switch's limits, and what it
does to the viscous heating in shear and in compression."""
from __future__ import annotations

import numpy as np
import pytest

from hydro.estimators import get_estimator
from hydro.estimators.base import PairSet
from hydro.forces import Viscosity, balsara_factor, hydro_forces, velocity_gradient
from hydro.ic import glass, hex_lattice


def _medium(name, D, seed=2):
    """Particles, masses and the estimator's result: a 3D glass of 512 or a 2D triangular
    lattice of 32 per row jittered by 2 % of the spacing (so DTFE's Delaunay is unique)."""
    if D == 3:
        x = glass(512, 1.0, seed=seed)
    else:
        rng = np.random.default_rng(seed)
        x = np.mod(hex_lattice(32) + 0.02 / 32 * rng.standard_normal((32 * 36, 2)), 1.0)
    m = np.full(len(x), 1.0 / len(x))
    return x, m, get_estimator(name).compute(x, m, np.ones(D))


@pytest.mark.parametrize("name,D", [("sph", 3), ("dtfe", 3), ("sph", 2), ("dtfe", 2)])
def test_velocity_gradient_is_exact_for_linear_fields(name, D):
    """v = G x: the matrix-corrected pair sum returns G at every particle whose pairs do not
    cross the periodic seam (x in (0.3, 0.7)^D). Measured 0.9-5.3e-15; bound 1e-12. The
    switch's limits follow: pure shear (v_x = 2 y) has div v = 0, so f = 0 (measured < 4e-17,
    bound 1e-12); pure compression (v = -x) has curl v = 0, so f = D / (D + 1e-4 c/h) to
    round-off (bound 1e-12; without the absolute value of div v, f would be negative)."""
    rng = np.random.default_rng(3)
    x, m, dens = _medium(name, D)
    G = rng.standard_normal((D, D))
    inner = np.all((x > 0.3) & (x < 0.7), axis=1)
    assert inner.sum() >= 29
    err = np.abs(velocity_gradient(dens.pairs, x @ G.T)[inner] - G).max()
    assert err < 1e-12 * np.abs(G).max()
    c = np.full(len(x), 1.0)
    shear = np.zeros_like(x)
    shear[:, 0] = 2.0 * x[:, 1]
    assert balsara_factor(dens.pairs, shear, c, dens.h)[inner].max() < 1e-12
    f = balsara_factor(dens.pairs, -x, c, dens.h)[inner]
    np.testing.assert_allclose(f, D / (D + 1e-4 / dens.h[inner]), rtol=1e-12, atol=0)


def test_switch_is_off_where_the_gradient_is_undefined():
    """A particle whose pairs span fewer than D directions has no gradient (NaN) and keeps
    the full viscosity (f = 1): here three particles on a line in 3D."""
    pairs = PairSet(i=np.array([0, 1]), j=np.array([1, 2]),
                    dx=np.array([[-0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]),
                    vec=np.array([[0.1, 0.0, 0.0], [0.1, 0.0, 0.0]]))
    vel = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0], [0.0, 1.0, 0.0]])
    assert np.isnan(velocity_gradient(pairs, vel)).all()
    np.testing.assert_array_equal(balsara_factor(pairs, vel, np.ones(3), np.ones(3)), 1.0)


@pytest.mark.parametrize("name,shear_bound", [("sph", 0.01), ("dtfe", 0.03)])
def test_switch_removes_shear_heating_and_keeps_compression(name, shear_bound):
    """Viscous heating sum m dA/dt with the switch over without it, on a 4096-particle glass
    at uniform entropy (c = 1.29):
    - shear v_x = 0.5 sin(2 pi y): measured 0.0025 (SPH) and 0.010 (DTFE, whose pair
      vectors are noisier on a glass); bounds 0.01 and 0.03. The switch is what makes SPH's
      Kelvin-Helmholtz layers keep their width.
    - converging flow v_x = -0.5 sin(2 pi x) (curl-free): measured 0.995 and 0.983; bound
      0.97 (f falls only where div v passes through zero).
    Total energy stays conserved pair by pair either way: the factor (f_i + f_j)/2 is
    symmetric (test_hydro_core's direct evaluation)."""
    x = glass(4096, 1.0, seed=0)
    n = len(x)
    m = np.full(n, 1.0 / n)
    A = np.ones(n)
    dens = get_estimator(name).compute(x, m, np.ones(3))

    def heating(v, balsara):
        return (m * hydro_forces(dens, v, m, A, 5.0 / 3.0, Viscosity(balsara=balsara)).dAdt).sum()

    shear = np.zeros_like(x)
    shear[:, 0] = 0.5 * np.sin(2.0 * np.pi * x[:, 1])
    squeeze = np.zeros_like(x)
    squeeze[:, 0] = -0.5 * np.sin(2.0 * np.pi * x[:, 0])
    assert heating(shear, False) > 0 and heating(squeeze, False) > 0
    assert heating(shear, True) / heating(shear, False) < shear_bound
    assert heating(squeeze, True) / heating(squeeze, False) > 0.97


def test_switch_with_block_steps_is_refused():
    """Block substeps build only the pairs that touch the active particles, so an inactive
    neighbour's f would come from part of its pairs: refused with the remedy."""
    from hydro.particles import Particles
    from hydro.simulation import Simulation
    x = glass(512, 1.0, seed=2)
    p = Particles(x, np.zeros_like(x), 1.0 / len(x), 1.0)
    with pytest.raises(ValueError, match="timestepping='global' or Viscosity"):
        Simulation(p, "sph", box=1.0, viscosity=Viscosity(balsara=True), timestepping="block")
