"""Orbits in the static halo potentials: energy error against cost, global and block steps.

    python experiments/orbits.py [--orbits 100]

Test particles (no self-gravity) in each potential of hydro.gravity.potentials used by the
seed's galaxies (the ch. 4 cored-Gaussian halo, the ch. 2 NFW halo) and in a Hernquist
sphere: a circular orbit at 2 kpc and an eccentric one (apocentre 6 kpc, half the
circular speed tangentially) for ``--orbits`` periods of the eccentric orbit, with the halo
effect's step limit (a fraction of the local circular period 2 pi sqrt(r/|a|)) at 0.01,
0.005, 0.0025 and 0.00125. Reports the largest |dE/E| along the run and the steps taken;
writes experiments/output/orbits/orbits.json.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def run(halo, pot, units, fraction, mode, orbits):
    from hydro.effects.gravity import Halo
    from hydro.particles import DARK, Particles
    from hydro.simulation import Simulation
    r0 = np.array([2.0, 6.0])
    vc = pot.circular_velocity(r0)
    pos = np.c_[r0, 0 * r0, 0 * r0]
    vel = np.c_[0 * r0, vc * np.array([1.0, 0.5]), 0 * r0]
    T = 2 * np.pi * 6.0 / vc[1]                       # of order the eccentric orbit's period
    p = Particles(pos, vel, 1.0, 0.0, DARK)
    sim = Simulation(p, "sph", box=None, effects=[Halo(**halo, timestep_fraction=fraction)],
                     units=units, timestepping=mode, dt_max=T / 16 if mode == "block" else np.inf)

    def energy():
        r = np.sqrt((sim.particles.pos ** 2).sum(axis=1))
        return 0.5 * (sim.particles.vel ** 2).sum(axis=1) + pot.potential(r)
    E0 = energy()
    worst = np.zeros(2)
    steps = 0
    wall0 = time.perf_counter()
    while sim.t < orbits * T:
        sim.step()
        steps += 1
        if sim.synchronised:
            worst = np.maximum(worst, np.abs(energy() / E0 - 1))
    return {"fraction": fraction, "mode": mode, "steps": steps,
            "circular_dE": float(worst[0]), "eccentric_dE": float(worst[1]),
            "wall_s": time.perf_counter() - wall0}


def main(argv=None):
    from hydro import gravity
    from hydro.units import CODE
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--orbits", type=float, default=100)
    args = ap.parse_args(argv)
    cases = {
        "cored-gaussian": (dict(profile="cored-gaussian", rho0=2e7, r_core=2.0, r_cut=20.0),
                           gravity.CoredGaussian(2e7, 2.0, 20.0)),
        "nfw": (dict(profile="nfw", rho_s=4e7, r_s=6.0), gravity.NFW(4e7, 6.0)),
        "hernquist": (dict(profile="hernquist", mass=1e10, a=2.0), gravity.Hernquist(1e10, 2.0)),
    }
    rows = []
    for name, (halo, pot) in cases.items():
        for fraction in (0.01, 0.005, 0.0025, 0.00125):
            for mode in ("global", "block"):
                r = {"potential": name, **run(halo, pot, CODE, fraction, mode, args.orbits)}
                rows.append(r)
                print(f"{name:15s} f={fraction:<8g} {mode:6s} steps {r['steps']:7d} "
                      f"circular |dE/E| {r['circular_dE']:.1e} eccentric {r['eccentric_dE']:.1e}",
                      flush=True)
    out = HERE / "output" / "orbits"
    out.mkdir(parents=True, exist_ok=True)
    (out / "orbits.json").write_text(json.dumps({"orbits": args.orbits, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
