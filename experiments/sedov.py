"""Sedov-Taylor blast wave (seed ch. 3.4, Fig. 3.2) with SPH and DTFE.

Runs the shipped ``sedov`` scene (E = 1 into one particle for SPH, the 8 nearest for DTFE,
rho = 1 glass, background at the minimum temperature, gamma 5/3) and compares the spherically
averaged density profile with the self-similar solution (hydro.analytic.sedov) at t = 0.01,
0.02, 0.04, against R = 1.15167 (E t^2 / rho)^(1/5), with two measures of the shock radius:

- R_K (the headline): the kinetic-energy-weighted mean radius of the particles,
  sum m v^2 r / sum m v^2, divided by its self-similar value 0.933 R
  (hydro.analytic.sedov.kinetic_radius). It uses positions and velocities only: no density
  estimate, no binning, no threshold, the same for both estimators;
- R_half: where the binned density profile falls, outside its peak, to halfway between peak
  and background. The kernel (or tessellation) spreads the thin shell over a few smoothing
  lengths, and the outer half-maximum of a smoothed shell lies outside the shell, so R_half
  overestimates R by a fraction of h (kept for comparison with the earlier runs).

Energy conservation is the total energy against E. The particles at each time are saved
(sedov_<estimator>_t<t>.npz: pos, vel, mass, rho) for further analysis.

Outputs (experiments/output/sedov/): sedov_profiles.png (Fig. 3.2 style), sedov.json.

    python experiments/sedov.py [--n 64000] [--estimators sph dtfe]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hydro import scene as S  # noqa: E402
from hydro.analytic import sedov  # noqa: E402


def radial_profile(sim, nbins=40, rmax=0.5, field=None):
    """Spherically averaged density (or ``field``) of the gas in nbins shells about the box
    centre."""
    d = sim.particles.pos[:sim.n_gas] - 0.5 * sim.box
    r = np.sqrt((d ** 2).sum(axis=1))
    edges = np.linspace(0, rmax, nbins + 1)
    idx = np.digitize(r, edges) - 1
    ok = (idx >= 0) & (idx < nbins)
    q = sim.dens.rho if field is None else field
    cnt = np.bincount(idx[ok], minlength=nbins)
    mean = np.bincount(idx[ok], weights=q[ok], minlength=nbins) / np.maximum(cnt, 1)
    return 0.5 * (edges[1:] + edges[:-1]), mean, r


def shock_radius(rc, mean, rho0=1.0):
    """R_half: where the binned profile falls, outside its peak, to halfway between the peak
    and the background. For a smoothed step this is the discontinuity; for the thin Sedov
    shell it lies outside it (module docstring)."""
    k = int(np.argmax(mean))
    half = rho0 + 0.5 * (mean[k] - rho0)
    for j in range(k, len(mean) - 1):
        if mean[j + 1] < half <= mean[j]:
            return rc[j] + (mean[j] - half) / (mean[j] - mean[j + 1]) * (rc[j + 1] - rc[j])
    return rc[k]


def run(estimator, n, times, seed=1, out=None):
    r = S.load("sedov", [f"ic.n={n}", f"ic.seed={seed}", f"hydro.estimator='{estimator}'"])
    sim, q = S.build(r)
    E0 = sim.energy()["total"]
    rows, profiles = [], []
    t0 = time.time()
    for t in times:
        sim.run(t)
        rc, mean, _ = radial_profile(sim)
        Rs = shock_radius(rc, mean)
        R_exact = float(sedov.shock_radius(t, q["ic"]["energy"], q["ic"]["density"], sim.gamma))
        p = sim.particles
        RK = sedov.kinetic_radius(p.pos, p.vel, p.mass, 0.5 * sim.box, sim.box, sim.gamma)
        if out is not None:
            np.savez_compressed(out / f"sedov_{estimator}_t{t:g}.npz", pos=p.pos, vel=p.vel,
                                mass=p.mass, rho=sim.dens.rho, t=sim.t)
        rows.append({"t": t, "R_kinetic": RK, "R_kinetic_rel_error": RK / R_exact - 1,
                     "R_shock": float(Rs), "R_exact": R_exact,
                     "R_rel_error": float(Rs / R_exact - 1),
                     "energy_error": float(sim.energy()["total"] / E0 - 1),
                     "peak_density": float(mean.max()), "steps": sim.step_count,
                     "wall_s": time.time() - t0})
        profiles.append((t, rc, mean))
        print(json.dumps(rows[-1]), flush=True)
    return rows, profiles, sim.timing


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=64000)
    ap.add_argument("--estimators", nargs="+", default=["sph", "dtfe"])
    ap.add_argument("--times", nargs="+", type=float, default=[0.01, 0.02, 0.04])
    ap.add_argument("--seed", type=int, default=1,
                    help="glass seed (default 1: the cached glass of the two-phase box)")
    ap.add_argument("--out", default="experiments/output/sedov")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    fig, axes = plt.subplots(1, len(a.estimators), figsize=(6 * len(a.estimators), 4.5), squeeze=False)
    for ax, est in zip(axes[0], a.estimators):
        print(f"sedov: {est}, N = {a.n}", flush=True)
        rows, profiles, timing = run(est, a.n, a.times, a.seed, out)
        results[est] = {"rows": rows, "timing": timing, "n": a.n}
        r = np.linspace(1e-3, 0.5, 500)
        for (t, rc, mean), c in zip(profiles, ("C0", "C1", "C2", "C3")):
            ax.plot(rc, mean, "o", ms=3, color=c, label=f"t = {t:g}")
            ax.plot(r, sedov.profile(r, t)[0], "-", color=c, lw=1)
        ax.set_xlabel("r")
        ax.set_ylabel(r"$\langle\rho\rangle$ (spherical average)")
        ax.set_title(f"{est.upper()}, N = {a.n}")
        ax.legend()
    fig.suptitle("Sedov-Taylor point explosion: binned density (points) vs self-similar solution (lines)")
    fig.tight_layout()
    fig.savefig(out / "sedov_profiles.png", dpi=130)
    (out / "sedov.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {out}/sedov_profiles.png and sedov.json")


if __name__ == "__main__":
    main()
