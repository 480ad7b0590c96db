"""A run folder belongs to one run; --resume checks the scene; SIGTERM stops cleanly; the
energy a scene asks for is the energy the run starts with."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest

from hydro import scene as S
from hydro.run import Runner, run_id_of
from hydro.schema import InputError

OV = ["ic.n=400", "run.t_end='8 Myr'", "run.snapshot_every='2 Myr'"]


def _run(out, overrides=OV, **kw):
    runner = Runner(S.load("two-phase-box-small", overrides), out=out, quiet=True, **kw)
    runner.run()
    return runner


def test_run_id_in_params_and_every_snapshot(tmp_path):
    runner = _run(tmp_path / "a")
    info = tomllib.loads((tmp_path / "a" / "params.toml").read_text())["run_info"]
    assert info["id"] == runner.run_id
    snaps = runner.snapshot_paths()
    assert len(snaps) == 5                                    # 0, 2, 4, 6, 8 Myr
    assert {run_id_of(p)[0] for p in snaps} == {runner.run_id}
    # params.toml is a scene: it runs as one (a new run with its own id)
    again = S.load(str(tmp_path / "a" / "params.toml"))
    assert again == runner.resolved


def test_new_run_refuses_another_runs_folder(tmp_path):
    first = _run(tmp_path / "a")
    with pytest.raises(InputError, match=rf"holds a run \(run {first.run_id}, 5 snapshots.*--resume.*--overwrite"):
        Runner(S.load("two-phase-box-small", OV), out=tmp_path / "a", quiet=True)
    # --overwrite removes the old files (an effect's event log too): afterwards only the new
    # run's snapshots are there
    (tmp_path / "a" / "star_formation_events.csv").write_text("time,star_mass\n1.0,2.0\n")
    second = _run(tmp_path / "a", OV[:2] + ["run.snapshot_every='4 Myr'"], overwrite=True)
    assert not (tmp_path / "a" / "star_formation_events.csv").exists()
    snaps = second.snapshot_paths()
    assert len(snaps) == 3 and {run_id_of(p)[0] for p in snaps} == {second.run_id}
    assert second.run_id != first.run_id
    log = (tmp_path / "a" / "run.log").read_text()
    assert log.count("done:") == 1


def test_resume_checks_before_building(tmp_path, monkeypatch):
    import hydro.scene
    calls = []
    real_build = hydro.scene.build
    monkeypatch.setattr(hydro.scene, "build", lambda r, *a: calls.append(1) or real_build(r, *a))
    r = S.load("two-phase-box-small", OV)
    for folder in (tmp_path / "missing", tmp_path):
        with pytest.raises(InputError, match="--resume: no snapshot_NNNN.hdf5"):
            Runner(r, out=folder, resume=True, quiet=True)
    assert not calls and not (tmp_path / "missing").exists()


def test_failed_build_leaves_no_folder(tmp_path, monkeypatch):
    import hydro.ic
    def broken(*a, **k):
        raise RuntimeError("glass failed")
    monkeypatch.setattr(hydro.ic, "glass", broken)
    with pytest.raises(RuntimeError):
        Runner(S.load("two-phase-box-small", OV), out=tmp_path / "new", quiet=True)
    assert not (tmp_path / "new").exists()


def test_resume_refuses_changed_parameters_and_keeps_the_id(tmp_path):
    out = tmp_path / "a"
    r = S.load("two-phase-box-small", OV)
    first = Runner(r, out=out, quiet=True)
    first.run(max_steps=2)
    changed = S.load("two-phase-box-small", OV + ["hydro.estimator='dtfe'",
                                                  "effects.cooling.G0=100"])
    with pytest.raises(InputError, match=r"effects.cooling.G0: saved 1.7, now 100.*"
                                         r"hydro.estimator: saved 'sph', now 'dtfe'"):
        Runner(changed, out=out, resume=True, quiet=True)
    nocool = S.load("two-phase-box-small", OV)
    del nocool["effects"]["cooling"]
    with pytest.raises(InputError, match="effect cooling: listed in the saved run, absent now"):
        Runner(nocool, out=out, resume=True, quiet=True)
    # the end time and the cadences may change; params.toml then says so, with the same id
    longer = S.load("two-phase-box-small", ["ic.n=400", "run.t_end='10 Myr'",
                                            "run.snapshot_every='2 Myr'", "run.log_every=3"])
    resumed = Runner(longer, out=out, resume=True, quiet=True)
    assert resumed.run_id == first.run_id
    resumed.run()
    saved = tomllib.loads((out / "params.toml").read_text())
    assert saved["run"]["t_end"] == "10 Myr" and saved["run_info"]["id"] == first.run_id
    with pytest.raises(InputError, match="has reached run.t_end"):
        Runner(longer, out=out, resume=True, quiet=True)


def test_resume_accepts_keys_the_code_gained_since_at_their_defaults(tmp_path):
    """A run started before a key existed has no such key in its params.toml: it resumes
    with the key at its default (the old behaviour) and refuses any other value."""
    out = tmp_path / "a"
    Runner(S.load("two-phase-box-small", OV), out=out, quiet=True).run(max_steps=2)
    p = out / "params.toml"
    text = p.read_text()
    assert "h2_cooling = false" in text
    p.write_text(text.replace("h2_cooling = false\n", ""))       # as an older code wrote it
    Runner(S.load("two-phase-box-small", OV), out=out, resume=True, quiet=True)
    with pytest.raises(InputError, match="h2_cooling: saved false, now true"):
        Runner(S.load("two-phase-box-small", OV + ["effects.cooling.h2_cooling=true",
                                                   "effects.h2.dispersion=fixed"]),
               out=out, resume=True, quiet=True)


def test_resume_refuses_a_folder_that_mixes_runs(tmp_path):
    a = Runner(S.load("two-phase-box-small", OV), out=tmp_path / "a", quiet=True)
    a.run(max_steps=2)
    b = _run(tmp_path / "b", OV[:1] + ["run.t_end='8 Myr'", "run.snapshot_every='1 Myr'"])
    stray = b.snapshot_paths()[-1]
    os.replace(stray, tmp_path / "a" / "snapshot_0009.hdf5")
    with pytest.raises(InputError, match=rf"mixes runs: snapshot_0009.hdf5 belongs to run "
                                         rf"{b.run_id}, params.toml to run {a.run_id}"):
        Runner(S.load("two-phase-box-small", OV), out=tmp_path / "a", resume=True, quiet=True)


def test_sigterm_writes_a_snapshot_and_resumes_bit_for_bit(tmp_path):
    ov = ["ic.n=400", "run.t_end='40 Myr'", "run.snapshot_every='100 Myr'", "run.log_every=1"]
    straight = _run(tmp_path / "straight", ov)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "hydro.cli", "run", "two-phase-box-small", "--out", str(out),
           "--quiet"] + [x for o in ov for x in ("--set", o)]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    log = out / "run.log"
    deadline = time.time() + 120
    while time.time() < deadline and not (log.exists() and log.read_text().count("step ") >= 3):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    text = log.read_text()
    assert "stopped by SIGTERM" in text, text
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    t_stop = run_id_of(snaps[-1])[1]
    assert 0 < t_stop < 0.9 * straight.t_end            # stopped mid-run, with a snapshot
    resumed = Runner(S.load("two-phase-box-small", ov), out=out, resume=True, quiet=True)
    assert resumed.run() == 0
    for name in ("pos", "vel", "entropy", "mass", "ids"):
        assert np.array_equal(getattr(straight.sim.particles, name),
                              getattr(resumed.sim.particles, name)), name


@pytest.mark.parametrize("estimator", ["sph", "dtfe"])
def test_sedov_starts_with_the_scene_energy(estimator):
    """The blast energy is ic.energy to round-off for either estimator (the entropies are set
    from the estimator's density, not the nominal one: 1.009 / 1.041 before)."""
    r = S.load("sedov", ["ic.n=4096", f"hydro.estimator='{estimator}'", "ic.energy=2.5"])
    sim, q = S.build(r)
    p = sim.particles
    n_inject = 1 if estimator == "sph" else 8
    m = p.mass[0]
    background = q["ic"]["u_background"] * m * (p.n - n_inject)
    E = sim.thermal_energy()
    assert abs(E - background - 2.5) < 1e-12 * 2.5
    assert sim.kinetic_energy() == 0.0


def test_glass_starts_at_the_scene_temperature():
    r = S.load("two-phase-box-small", ["ic.n=512", "ic.temperature='8000 K'"])
    sim, _ = S.build(r)
    T = sim.particles.fields["Temperature"]
    # dalgarno-mccray: fixed x_e, so T(u) is exact for every particle whatever its density
    assert np.abs(T / 8000.0 - 1).max() < 1e-12
    assert np.std(sim.dens.rho) / np.mean(sim.dens.rho) > 1e-4   # the density is not uniform
