"""Does the moment-based stellar disk of hydro.ic.galaxy stay put? (issue 15's condition for
replacing the seed's Kuijken-Dubinski disk: surface density and sigma_z profiles within 10 %
over 500 Myr of a star-only run.)

The ch. 4 dwarf's stellar disk (1.5e8 Msun, R_d 0.5 kpc, h_z 0.2 kpc, Q = 1.5 at 2.4 R_d) in
the cored-Gaussian halo (2e7 Msun/kpc^3, 2, 20 kpc), stars only (n_gas = 0: the IC is built
for the stars' own potential), self-gravity (tree, softening 30 pc) + halo, block steps with
dt_max 5 Myr, to 500 Myr. Surface density and sigma_z in radial bins holding >= 2000 stars
(Poisson scatter of Sigma <= 2.2 %), compared with t = 0 every 50 Myr.

    python experiments/galaxy_ic.py [N_STAR]      (default 1e5, the seed's ch. 4 number)

Writes experiments/output/galaxy_ic/profiles.png and numbers.json.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from hydro.effects import Gravity, Halo
from hydro.ic import galaxy as G
from hydro.simulation import Simulation

OUT = Path(__file__).parent / "output" / "galaxy_ic"
HALO = {"profile": "cored-gaussian", "rho0": 2e7, "r_core": 2.0, "r_cut": 20.0}
EDGES = np.array([0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5])


def profiles(p):
    R = np.hypot(p.pos[:, 0], p.pos[:, 1])
    k = np.digitize(R, EDGES) - 1
    area = np.pi * np.diff(EDGES ** 2)
    sig = np.array([p.mass[k == i].sum() for i in range(len(area))]) / area
    sz = np.array([p.vel[k == i, 2].std() for i in range(len(area))])
    cnt = np.bincount(k[k < len(area)], minlength=len(area))
    return sig, sz, cnt


def main(n=100000):
    OUT.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    p, info = G.build({"n_gas": 0, "n_star": n}, HALO, {"softening_star": 0.03})
    t_ic = time.perf_counter() - t0
    s0, z0, cnt = profiles(p)
    sim = Simulation(p, "sph", effects=[Gravity(softening_star=0.03), Halo(**HALO)],
                     units=G.CODE, timestepping="block", dt_max=5 * G._MYR)
    times, dsig, dsz = [], [], []
    t0 = time.perf_counter()
    for t in range(50, 501, 50):
        sim.run(t * G._MYR)
        s, z, _ = profiles(sim.particles)
        times.append(t)
        dsig.append(s / s0 - 1)
        dsz.append(z / z0 - 1)
        print(f"t = {t} Myr ({time.perf_counter() - t0:.0f} s): max |dSigma/Sigma| "
              f"{np.abs(dsig[-1]).max():.3f}, max |dsigma_z/sigma_z| {np.abs(dsz[-1]).max():.3f}",
              flush=True)
    t_run = time.perf_counter() - t0
    dsig, dsz = np.array(dsig), np.array(dsz)
    res = {"n_star": n, "ic_build_s": t_ic, "run_s": t_run, "steps": sim.step_count,
           "bins_kpc": EDGES.tolist(), "stars_per_bin": cnt.tolist(),
           "poisson_sigma_max": float(1 / np.sqrt(cnt.min())),
           "max_abs_dSigma": float(np.abs(dsig).max()), "max_abs_dsigma_z": float(np.abs(dsz).max()),
           "max_abs_dSigma_by_bin": np.abs(dsig).max(axis=0).tolist(),
           "max_abs_dsigma_z_by_bin": np.abs(dsz).max(axis=0).tolist(),
           "dSigma_500": dsig[-1].tolist(), "dsigma_z_500": dsz[-1].tolist()}
    (OUT / "numbers.json").write_text(json.dumps(res, indent=1))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    Rc = 0.5 * (EDGES[1:] + EDGES[:-1])
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for j, t in enumerate(times):
        c = plt.cm.viridis(j / (len(times) - 1))
        ax[0].plot(Rc, 1 + dsig[j], color=c, label=f"{t} Myr" if j % 3 == 0 or j == len(times) - 1 else None)
        ax[1].plot(Rc, 1 + dsz[j], color=c)
    for a, name in zip(ax, ("Sigma(R, t) / Sigma(R, 0)", "sigma_z(R, t) / sigma_z(R, 0)")):
        a.axhspan(0.9, 1.1, color="0.9")
        a.set_xlabel("R [kpc]")
        a.set_ylabel(name)
        a.set_ylim(0.8, 1.2)
    ax[0].legend(fontsize=8)
    fig.suptitle(f"ch. 4 dwarf stellar disk alone, N = {n}: 0-500 Myr (grey: +-10 %)")
    fig.tight_layout()
    fig.savefig(OUT / "profiles.png", dpi=110)
    print(json.dumps({k: v for k, v in res.items() if not isinstance(v, list)}, indent=1))


if __name__ == "__main__":
    main(int(float(sys.argv[1])) if len(sys.argv) > 1 else 100000)
