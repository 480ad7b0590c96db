"""Does the stellar disk of hydro.ic.galaxy stay put? (issue 15's condition for replacing the
seed's Kuijken-Dubinski disk: surface density and sigma_z profiles within 10 % over 500 Myr of
a star-only run.) Both of its disks: the distribution-function disk (default) and the
moment-based one.

The ch. 4 dwarf's stellar disk (1.5e8 Msun, R_d 0.5 kpc, h_z 0.2 kpc, Q = 1.5 at 2.4 R_d) in
the cored-Gaussian halo (2e7 Msun/kpc^3, 2, 20 kpc), stars only (n_gas = 0: the IC is built
for the stars' own potential), self-gravity (tree, softening 30 pc) + halo, block steps with
dt_max 5 Myr. Surface density and sigma_z in radial bins holding >= 2000 stars
(Poisson scatter of Sigma <= 2.2 %), every 50 Myr.

    python experiments/galaxy_ic.py [N_STAR [RELAX_MYR [df|moments]]]
        (defaults 1e5, the seed's ch. 4 number, 200 Myr, and the distribution-function disk;
        "moments" is the moment-based disk of stop 12 for comparison)

The galaxy scenes' stars are live during the gas's isothermal settling (settle_time, 200 Myr),
so the disk a run starts from has been relaxed in the potential for that long. The run goes to
RELAX + 500 Myr and compares both the 500 Myr after the unrelaxed IC (t_ref = 0) and the 500 Myr
after the relaxation (t_ref = RELAX) with their reference profiles.

Writes experiments/output/galaxy_ic/profiles_<method>.png and numbers_<method>.json.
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


def main(n=100000, relax=200, method="df"):
    OUT.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    p, info = G.build({"n_gas": 0, "n_star": n, "star_velocities": method}, HALO,
                      {"softening_star": 0.03})
    t_ic = time.perf_counter() - t0
    sim = Simulation(p, "sph", effects=[Gravity(softening_star=0.03), Halo(**HALO)],
                     units=G.CODE, timestepping="block", dt_max=5 * G._MYR)
    prof = {0: profiles(sim.particles)}
    cnt = prof[0][2]
    t0 = time.perf_counter()
    for t in range(50, relax + 501, 50):
        sim.run(t * G._MYR)
        prof[t] = profiles(sim.particles)
        print(f"t = {t} Myr ({time.perf_counter() - t0:.0f} s)", flush=True)
    t_run = time.perf_counter() - t0

    def against(t_ref):
        """Relative changes of Sigma and sigma_z over the 500 Myr after t_ref."""
        s0, z0, _ = prof[t_ref]
        ts = [t for t in prof if t_ref < t <= t_ref + 500]
        ds = np.array([prof[t][0] / s0 - 1 for t in ts])
        dz = np.array([prof[t][1] / z0 - 1 for t in ts])
        return ts, ds, dz

    res = {"n_star": n, "relax_myr": relax, "star_velocities": method, "ic_build_s": t_ic,
           "run_s": t_run, "steps": sim.step_count, "bins_kpc": EDGES.tolist(), "stars_per_bin": cnt.tolist(),
           "poisson_sigma_max": float(1 / np.sqrt(cnt.min()))}
    for label, t_ref in (("unrelaxed", 0), ("relaxed", relax)):
        ts, ds, dz = against(t_ref)
        res[label] = {"t_ref_myr": t_ref, "max_abs_dSigma": float(np.abs(ds).max()),
                      "max_abs_dsigma_z": float(np.abs(dz).max()),
                      "max_abs_dSigma_by_bin": np.abs(ds).max(axis=0).tolist(),
                      "max_abs_dsigma_z_by_bin": np.abs(dz).max(axis=0).tolist(),
                      "max_abs_dSigma_by_time": np.abs(ds).max(axis=1).tolist(),
                      "dSigma_end": ds[-1].tolist(), "dsigma_z_end": dz[-1].tolist()}
        print(f"{label} (from t = {t_ref} Myr, 500 Myr): max |dSigma/Sigma| "
              f"{res[label]['max_abs_dSigma']:.3f}, max |dsigma_z/sigma_z| "
              f"{res[label]['max_abs_dsigma_z']:.3f}", flush=True)
    (OUT / f"numbers_{method}.json").write_text(json.dumps(res, indent=1))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    Rc = 0.5 * (EDGES[1:] + EDGES[:-1])
    fig, ax = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True)
    for row, (label, t_ref) in enumerate((("unrelaxed", 0), ("relaxed", relax))):
        ts, ds, dz = against(t_ref)
        for j, t in enumerate(ts):
            c = plt.cm.viridis(j / max(1, len(ts) - 1))
            lab = f"{t - t_ref} Myr" if j % 3 == 0 or j == len(ts) - 1 else None
            ax[row, 0].plot(Rc, 1 + ds[j], color=c, label=lab)
            ax[row, 1].plot(Rc, 1 + dz[j], color=c)
        for a, name in zip(ax[row], ("Sigma(R, t) / Sigma(R, t_ref)",
                                     "sigma_z(R, t) / sigma_z(R, t_ref)")):
            a.axhspan(0.9, 1.1, color="0.9")
            a.set_ylabel(name)
            a.set_ylim(0.8, 1.2)
            a.set_title(f"{label}: t_ref = {t_ref} Myr", fontsize=9)
        ax[row, 0].legend(fontsize=7)
    for a in ax[1]:
        a.set_xlabel("R [kpc]")
    fig.suptitle(f"ch. 4 dwarf stellar disk ({method}) alone, N = {n}: 500 Myr after the IC "
                 f"and after {relax} Myr of relaxation (grey: +-10 %)")
    fig.tight_layout()
    fig.savefig(OUT / f"profiles_{method}.png", dpi=110)
    print(json.dumps({k: v for k, v in res.items() if not isinstance(v, (list, dict))}, indent=1))


if __name__ == "__main__":
    main(int(float(sys.argv[1])) if len(sys.argv) > 1 else 100000,
         int(sys.argv[2]) if len(sys.argv) > 2 else 200,
         sys.argv[3] if len(sys.argv) > 3 else "df")
