"""The h2 effect (hydro.effects.h2): eq. 6.31's dispersion against a direct sum, the step the
effect takes against the library's, restarts, and the scene checks."""
import numpy as np
import pytest

from hydro import scene as S
from hydro.effects.h2 import sph_dispersion
from hydro.ism import h2
from hydro.schema import InputError

BOX = ["ic.n=512", "run.t_end='0.5 Myr'", "run.snapshot_every='0.25 Myr'",
       "effects.h2.dispersion=fixed", "effects.h2.sigma_fixed=3.0", "effects.h2.f_initial=0.2"]


def test_sph_dispersion_is_the_direct_sum_of_eq_6_31():
    import sph
    from sph.kernel import W
    rng = np.random.default_rng(3)
    n = 600
    x = rng.random((n, 3))
    m = rng.uniform(0.5, 1.5, n)
    v = rng.normal(size=(n, 3)) * 2.0 + 5.0 * x          # a shear plus noise
    est = sph.estimate(x, m, n_neighbours=40, box=1.0, neighbours=True, pairs=True)
    pr = est.pairs
    act = np.arange(0, n, 7)
    sig = sph_dispersion(n, act, pr.i, pr.j, pr.dx, est.h, m, est.rho, v)
    for k, j in enumerate(act):
        d = x - x[j]
        d -= np.round(d)                                  # minimum image
        w = m * W(np.sqrt((d * d).sum(axis=1)), est.h[j], 3) / est.rho[j]
        mean = (w[:, None] * v).sum(axis=0) / w.sum()
        ref = np.sqrt((w * ((v - mean) ** 2).sum(axis=1)).sum() / w.sum())
        assert sig[k] == pytest.approx(ref, rel=1e-11)
    # a uniform flow has none
    u = np.tile([3.0, -1.0, 2.0], (n, 1))
    assert np.abs(sph_dispersion(n, act, pr.i, pr.j, pr.dx, est.h, m, est.rho, u)).max() < 1e-12


def test_the_effect_takes_the_librarys_step():
    """One global step of the box: H2Fraction is h2.step from f_initial with the step's
    n_H, T, G0 and x_e (fixed sigma_vel: the velocities change within the step)."""
    r = S.load("two-phase-box-small", BOX)
    sim, q = S.build(r)
    f0 = sim.particles.fields["H2Fraction"][:sim.n_gas].copy()
    assert np.all(f0 == 0.2)
    sim.step()
    eff = next(e for e in sim.effects if e.name == "h2")
    g = np.arange(sim.n_gas)
    n_H, T, G0, sig, x_e = eff.inputs(sim, g)
    dt = sim.units.to_cgs(sim.t, "time")
    expect = h2.step(f0, dt, n_H, T, G0, eff.Z, sig, x_e, params=eff.h2p)
    assert np.allclose(sim.particles.fields["H2Fraction"][:sim.n_gas], expect, rtol=1e-12)
    # warm gas at 0.3 cm^-3 in a 1.7 G0 field: photodestruction lowers f_m everywhere
    assert np.all(expect < 0.2)
    assert "f_H2" in eff.diagnostics(sim)


def test_h2_fraction_survives_a_restart_bit_for_bit(tmp_path):
    from hydro.run import Runner
    import h5py
    r = S.load("two-phase-box-small", BOX + ["effects.h2.dispersion=sph", "run.t_end='2 Myr'",
                                             "run.snapshot_every='0.5 Myr'"])
    straight = Runner(r, out=tmp_path / "s", quiet=True)
    straight.run()
    first = Runner(r, out=tmp_path / "r", quiet=True)
    first.run(max_steps=2)
    assert first.sim.t < straight.sim.t
    again = Runner(r, out=tmp_path / "r", resume=True, quiet=True)
    again.run()
    a, b = straight.sim.particles.fields["H2Fraction"], again.sim.particles.fields["H2Fraction"]
    assert np.array_equal(a, b)
    snap = sorted((tmp_path / "s").glob("snapshot_*.hdf5"))[-1]
    with h5py.File(snap) as f:
        assert np.array_equal(f["PartType0/H2Fraction"][...], a)


def test_scene_checks():
    with pytest.raises(InputError, match="needs the gas temperature"):
        S.load("two-phase-box-small", BOX + ["effects.cooling.model=none"])
    with pytest.raises(InputError, match="eq. 6.31 needs SPH"):
        S.load("two-phase-box-small", ["ic.n=512", "hydro.estimator=dtfe",
                                       "effects.h2.dispersion=sph"])
