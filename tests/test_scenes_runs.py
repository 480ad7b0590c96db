"""Scenes, the run loop's effect hooks, snapshots, restarts and the CLI."""
from __future__ import annotations

import subprocess
import sys

import h5py
import numpy as np
import pytest

from hydro import scene as S
from hydro.effects import REGISTRY, Effect
from hydro.run import Runner
from hydro.snapshot import Snapshot, write_snapshot
from hydro.units import CODE, MYR


def test_shipped_scenes_resolve():
    names = set(S.shipped_scenes())
    assert {"sod", "sedov", "two-phase-box", "two-phase-box-small"} <= names
    for name in names:
        r = S.load(name)
        assert r["scene"]["name"] == name
    box = S.load("two-phase-box")
    q = S.quantities(box)
    assert q["domain"]["box"][0] == pytest.approx(0.6)                      # kpc
    assert CODE.to_cgs(q["run"]["t_end"], "time") / MYR == pytest.approx(20.0)
    assert q["ic"]["density"] == ("n_H", pytest.approx(0.3))


def test_overrides_with_units_and_clear_errors():
    r = S.load("two-phase-box-small", ["run.t_end='5 Myr'", "ic.n=1000",
                                       "effects.cooling.G0=10", "hydro.estimator='dtfe'"])
    q = S.quantities(r)
    assert CODE.to_cgs(q["run"]["t_end"], "time") / MYR == pytest.approx(5.0)
    assert r["ic"]["n"] == 1000 and r["effects"]["cooling"]["G0"] == 10
    assert r["run"]["output"].endswith("dtfe")
    with pytest.raises(ValueError, match="valid keys.*t_end"):
        S.load("sod", ["run.t_edn=1.0"])
    with pytest.raises(ValueError, match="valid effects.*cooling"):
        S.load("sod", ["effects.cooolng.model='D'"])
    with pytest.raises(ValueError, match="valid sections"):
        S.load("sod", ["hydor.estimator='sph'"])
    with pytest.raises(ValueError, match="'3 kpc' is a length, not a time"):
        S.load("two-phase-box", ["run.t_end='3 kpc'"])
    with pytest.raises(ValueError, match="shipped scenes"):
        S.load("no-such-scene")
    with pytest.raises(ValueError, match="expected one of 'sph', 'dtfe'"):
        S.load("sod", ["hydro.estimator='voronoi'"])


class Spy(Effect):
    """An effect whose every hook raises: if the loop ever entered it, the run would fail."""
    name = "spy"

    def accelerations(self, sim):
        raise AssertionError("spy.accelerations entered")

    def sources(self, sim, dt):
        raise AssertionError("spy.sources entered")

    def timestep(self, sim, idx=None):
        raise AssertionError("spy.timestep entered")


def test_disabled_effects_are_never_entered(tmp_path, monkeypatch):
    import hydro.ism
    def forbidden(*a, **k):
        raise AssertionError("ISM rates evaluated in a scene without cooling")
    # a scene without cooling never touches the ISM solver ...
    monkeypatch.setattr(hydro.ism, "implicit_step", forbidden)
    monkeypatch.setattr(hydro.ism.ThermalModel, "rates", forbidden)
    monkeypatch.setitem(REGISTRY, "spy", Spy)
    r = S.load("sod", ["ic.n=1280", "run.t_end=0.01", "run.snapshot_every=0.01"])
    Runner(r, out=tmp_path / "a", quiet=True).run()
    # ... nor does one whose cooling model is "none" (each category has a "none" choice)
    r = S.load("two-phase-box-small", ["ic.n=512", "run.t_end='0.5 Myr'",
                                       "effects.cooling.model='none'"])
    runner = Runner(r, out=tmp_path / "b", quiet=True)
    assert not runner.sim._hooks["sources"]
    runner.run()
    # an effect listed in no scene is never called even though it is registered
    assert all(not isinstance(e, Spy) for e in runner.sim.effects)


def test_cooling_scene_cools(tmp_path, monkeypatch):
    r = S.load("two-phase-box-small", ["ic.n=512", "run.t_end='3 Myr'", "run.snapshot_every='1 Myr'"])
    runner = Runner(r, out=tmp_path, quiet=True)
    sim = runner.sim
    cooling = sim.effects[0]
    seen = []                                   # (dt, rho) of every cooling call

    def record(sim_, dt, sources=cooling.sources):
        seen.append((dt, sim_.dens.rho.copy()))
        sources(sim_, dt)
    monkeypatch.setattr(cooling, "sources", record)
    A0 = sim.particles.entropy.copy()
    runner.run()
    T = sim.particles.fields["Temperature"]
    # tcool(0.3 cm^-3, 1e4 K) = 0.43 Myr: after 3 Myr the gas has left 1e4 K for the
    # ~5000-8000 K end of the warm branch (hydro.ism equilibrium, see README)
    assert np.median(T) < 9000 and T.min() > 10
    # The operator-split solution per particle: hydro.ism's implicit step over the same dt
    # at the density the particle had, with the entropy constant in between (adiabatic).
    # What the reference leaves out is the viscous heating of the kicks (|dA/A| <= 1e-5
    # here). Measured max |T/T_ref - 1| = 3.9e-6; bound 3e-5. Cooling at 98 % of the rate
    # gives 3.5e-3, at half the rate 11 % (median 7193 K against 6651 K).
    from hydro.ism import implicit_step
    from hydro.thermo import entropy_from_energy, specific_energy
    u, g, A = sim.units, sim.gamma, A0
    assert len(seen) == sim.step_count >= 3
    for dt, rho in seen:
        n_H = cooling.model.hydrogen_density(u.to_cgs(rho, "density"))
        u0 = u.to_cgs(specific_energy(A, rho, g), "specific_energy")
        T_ref, u1 = implicit_step(cooling.model, n_H, u.to_cgs(dt, "time"), u=u0)
        A = entropy_from_energy(u.from_cgs(u1, "specific_energy"), rho, g)
    assert np.abs(T / T_ref - 1.0).max() < 3e-5
    snaps = runner.snapshot_paths()
    assert len(snaps) == 4                              # t = 0, 1, 2, 3 Myr
    log = (tmp_path / "run.log").read_text()
    assert "cold=" in log and "warm=" in log and "ETA" in log


def _final(tmp, overrides, stop_after=None):
    r = S.load("two-phase-box-small", overrides)
    runner = Runner(r, out=tmp, quiet=True)
    if stop_after is not None:
        runner.run(max_steps=stop_after)        # stops with a snapshot, like STOP or Ctrl-C
        # the stop is mid-run (else the resume below would test nothing)
        assert runner.sim.t < 0.9 * runner.t_end
        runner2 = Runner(r, out=tmp, resume=True, quiet=True)
        runner2.run()
        # the resumed run must have stepped on, else the comparison is of a snapshot only
        assert runner2.sim.step_count > stop_after
        return runner2.sim.particles
    runner.run()
    return runner.sim.particles


@pytest.mark.parametrize("estimator", ["sph", "dtfe"])
def test_restart_is_bit_for_bit(tmp_path, estimator):
    ov = ["ic.n=400", "run.t_end='8 Myr'", "run.snapshot_every='10 Myr'",
          f"hydro.estimator='{estimator}'"]
    straight = _final(tmp_path / "straight", ov)
    resumed = _final(tmp_path / "resumed", ov, stop_after=2)   # of ~7 steps to 8 Myr
    for name in ("pos", "vel", "entropy", "mass", "ids"):
        assert np.array_equal(getattr(straight, name), getattr(resumed, name)), name
    assert np.array_equal(straight.fields["Temperature"], resumed.fields["Temperature"])


def test_crashed_run_resumes_from_its_last_cadence_snapshot(tmp_path):
    """A run killed after a regular snapshot continues from it to the same end state."""
    ov = ["ic.n=400", "run.t_end='3 Myr'", "run.snapshot_every='1 Myr'"]
    straight = _final(tmp_path / "straight", ov)
    r = S.load("two-phase-box-small", ov)
    crashed = tmp_path / "crashed"
    Runner(r, out=crashed, quiet=True).run()
    for late in sorted(crashed.glob("snapshot_*.hdf5"))[2:]:   # lost in the "crash"
        late.unlink()
    assert Snapshot(sorted(crashed.glob("snapshot_*.hdf5"))[-1]).time > 0
    resumed = Runner(r, out=crashed, resume=True, quiet=True)
    resumed.run()
    for name in ("pos", "vel", "entropy"):
        assert np.array_equal(getattr(straight, name), getattr(resumed.sim.particles, name)), name
    assert len(resumed.snapshot_paths()) == 4                    # t = 0, 1, 2, 3 Myr


def test_resume_restores_the_run_state(tmp_path):
    """What --resume takes from the last snapshot is what the stopped run had in memory:
    time, step count, the random generator's state (advanced here, as an effect drawing
    random numbers would), the last accelerations, entropy rates and signal velocities."""
    r = S.load("two-phase-box-small", ["ic.n=400", "run.t_end='4 Myr'",
                                       "run.snapshot_every='10 Myr'"])
    first = Runner(r, out=tmp_path, quiet=True)
    first.sim.rng.random(17)
    first.run(max_steps=2)
    a = first.sim
    b = Runner(r, out=tmp_path, resume=True, quiet=True).sim
    assert b.t == a.t and b.step_count == a.step_count == 2
    assert b.rng.bit_generator.state == a.rng.bit_generator.state
    for name in ("acc", "dAdt", "vsig"):
        np.testing.assert_array_equal(getattr(b.forces, name), getattr(a.forces, name))
    np.testing.assert_array_equal(b.acc, a.acc)


def test_snapshot_round_trip_is_exact(tmp_path):
    """Every array written is read back bit for bit (float64 and int64 kept), with time,
    box, units, parameters and state; gas and star particles in their own groups."""
    from hydro.particles import GAS, STAR, Particles
    rng = np.random.default_rng(3)
    n_gas, n_star = 60, 15
    n = n_gas + n_star
    kind = np.where(np.arange(n) < n_gas, GAS, STAR)
    p = Particles(rng.random((n, 3)) * 0.6, rng.standard_normal((n, 3)), rng.random(n) + 0.5,
                  rng.random(n) + 1e-3, kind, 10**11 + 7919 * rng.permutation(n))
    p.add_field("Temperature")[:] = 10 ** rng.uniform(1, 8, n)
    p.add_field("ElectronFraction")[:] = rng.random(n)
    gas_fields = {"Density": rng.random(n_gas), "Acceleration": rng.standard_normal((n_gas, 3))}
    state = {"Step": 123, "RNG": np.random.default_rng(9).bit_generator.state,
             "NextSnapshot": 0.1 + 1e-17 * 3}
    params = {"scene": {"name": "round-trip"}, "run": {"t_end": 1.0 / 3.0}}
    t = 1.0 / 3.0 + 1e-16
    path = write_snapshot(tmp_path / "s.hdf5", p, t, [0.6, 0.6, 1.2], CODE, gas_fields,
                          params, state)
    snap = Snapshot(path)
    q = snap.particles(field_names=["Temperature", "ElectronFraction"])
    assert snap.time == t
    np.testing.assert_array_equal(snap.box, [0.6, 0.6, 1.2])
    for name in ("pos", "vel", "mass", "entropy", "kind", "ids"):
        a, b = getattr(p, name), getattr(q, name)
        assert b.dtype == a.dtype and np.array_equal(a, b), name
    for name in ("Temperature", "ElectronFraction"):
        assert q.fields[name].dtype == np.float64
        assert np.array_equal(q.fields[name], p.fields[name]), name
    for name, arr in gas_fields.items():
        got = snap.gas(name)
        assert got.dtype == arr.dtype and np.array_equal(got, arr), name
    assert snap.state == state and snap.params == params
    assert snap.units["Unit length in cgs (U_L)"] == CODE.length
    assert snap.units["Unit mass in cgs (U_M)"] == CODE.mass
    assert snap.units["Unit time in cgs (U_t)"] == CODE.time


def test_snapshot_write_is_atomic(tmp_path, monkeypatch):
    from hydro.particles import Particles
    p = Particles(np.random.default_rng(0).random((50, 3)), 0.0, 1.0, 1.0)
    path = tmp_path / "snap.hdf5"
    write_snapshot(path, p, 1.0, 1.0, CODE)
    before = path.read_bytes()

    def crash(*a, **k):
        raise KeyboardInterrupt("killed during the write")
    import hydro.snapshot
    monkeypatch.setattr(hydro.snapshot.os, "replace", crash)
    with pytest.raises(KeyboardInterrupt):
        write_snapshot(path, p, 2.0, 1.0, CODE)
    # the previous snapshot is untouched and still readable
    assert path.read_bytes() == before
    assert Snapshot(path).time == 1.0


def test_snapshot_layout_and_yt(tmp_path):
    r = S.load("two-phase-box-small", ["ic.n=512", "run.t_end='0.5 Myr'"])
    runner = Runner(r, out=tmp_path, quiet=True)
    runner.run()
    path = runner.snapshot_paths()[-1]
    with h5py.File(path) as f:
        for key in ("BoxSize", "NumPart_ThisFile", "NumPart_Total", "MassTable", "Time"):
            assert key in f["Header"].attrs
        # cooling, no star formation, feedback or stars
        flags = {k: int(f["Header"].attrs[k]) for k in ("Flag_Sfr", "Flag_Cooling",
                                                          "Flag_Feedback", "Flag_StellarAge")}
        assert flags == {"Flag_Sfr": 0, "Flag_Cooling": 1, "Flag_Feedback": 0,
                         "Flag_StellarAge": 0}
        for key in ("Coordinates", "Velocities", "Masses", "ParticleIDs", "InternalEnergy",
                    "Density", "SmoothingLength", "Temperature"):
            assert key in f["PartType0"]
        assert f["Code"].attrs["FormatVersion"] >= 1
        assert "two-phase-box-small" in f["Parameters"].attrs["json"]
    from hydro.snapshot import load_yt
    ds = load_yt(path)
    ad = ds.all_data()
    rho = ad["PartType0", "Density"].to("g/cm**3").value
    with h5py.File(path) as f:
        ours = f["PartType0/Density"][...] * CODE.density
    assert np.allclose(np.sort(rho), np.sort(ours), rtol=1e-10)


def test_cli_scenes_help_and_export_mesh(tmp_path):
    out = subprocess.run([sys.executable, "-m", "hydro.cli", "scenes"], capture_output=True,
                         text=True, check=True).stdout
    assert "two-phase-box-small" in out and "sedov" in out
    helptext = subprocess.run([sys.executable, "-m", "hydro.cli", "run", "--help"],
                              capture_output=True, text=True, check=True).stdout
    assert "--resume" in helptext and "STOP" in helptext
    r = S.load("two-phase-box-small", ["ic.n=512", "run.t_end='0.2 Myr'"])
    runner = Runner(r, out=tmp_path, quiet=True)
    runner.run()
    snap = runner.snapshot_paths()[-1]
    vtu = tmp_path / "mesh.vtu"
    subprocess.run([sys.executable, "-m", "hydro.cli", "export-mesh", str(snap), str(vtu)],
                   check=True, capture_output=True)
    import meshio
    mesh = meshio.read(vtu)
    assert "tetra" in mesh.cells_dict
    assert {"density_dtfe", "Temperature", "velocity"} <= set(mesh.point_data)
    P = mesh.points[mesh.cells_dict["tetra"]]
    V = np.abs(np.linalg.det(P[:, 1:] - P[:, :1])).sum() / 6
    assert V == pytest.approx(0.6**3, rel=1e-10)
    # the run as a time series
    snaps = runner.snapshot_paths()
    xdmf = tmp_path / "run.xdmf"
    subprocess.run([sys.executable, "-m", "hydro.cli", "export-mesh", *map(str, snaps),
                    str(xdmf)], check=True, capture_output=True)
    from dtfe.mesh import read_xdmf_series
    from hydro.snapshot import Snapshot
    series = read_xdmf_series(xdmf)
    assert len(series) == len(snaps) >= 2
    for (t, points, cells, pd, cd), path in zip(series, snaps):
        snap = Snapshot(path)
        assert t == pytest.approx(snap.time, rel=1e-12)
        # points are the particles plus the ghost images that close the periodic cells;
        # each carries its particle's data through the "particle" index
        np.testing.assert_array_equal(pd["Temperature"], snap.gas("Temperature")[pd["particle"]])
        assert np.array_equal(np.unique(pd["particle"]), np.arange(len(snap.gas("Temperature"))))
        assert pd["velocity"].shape == (len(points), 3)
