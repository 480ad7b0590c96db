"""The Sedov test of the three feedback methods (seed ch. 3.4, Figs 3.1-3.2).

Runs the shipped ``sedov-feedback`` scene (a glass of rho = 1 at the minimum temperature with
one star at the centre, no cooling, no gravity, block time steps) with E = 1 given by the
star at t = 0 through each method: SP (all into the nearest particle), KF (one kick to the
star's neighbours), PP (a pressure particle with A = 2/3, kept adiabatic). At t = 0.04:

- R_K, the kinetic-energy shock radius (hydro.analytic.sedov.kinetic_radius), against the
  analytic R = 1.15167 (E t^2/rho)^(1/5) = 0.318, and R_half, where the binned density
  falls outside its peak to half its height (experiments/sedov.py), with the peak density:
  the seed finds the shock contrast too low at this resolution;
- the anisotropy: R_K in each of the 8 octants about the star, their spread (max - min) and
  standard deviation over the mean (KF's random kicks might leave a direction imprint);
- the energy error: the largest |E_total - E_injected - E_0| over the synchronisation
  points (the energy of a live pressure particle counted in E_total), over E = 1;
- the total momentum, the wall time, the steps and particle updates.

Figures (experiments/output/sedov_feedback/): sedov_feedback_slices.png (Fig. 3.1: the
particles with |z| < 0.05, one panel per method), sedov_feedback_profiles.png (Fig. 3.2:
spherically averaged density against radius with the analytic solution), and
sedov_feedback_<n>.json with the numbers.

    python experiments/sedov_feedback.py [--n 64000] [--methods sp kf pp]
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

try:
    from experiments.plotting import save_figure
    from experiments.sedov import radial_profile, shock_radius
except ImportError:  # run as a script from experiments/
    from plotting import save_figure
    from sedov import radial_profile, shock_radius

NAMES = {"sp": "thermal (SP)", "kf": "kinetic (KF)", "pp": "pressure particle (PP)"}


def octant_radii(pos, vel, mass, centre, box, gamma):
    """R_K of the particles in each of the 8 octants about ``centre``."""
    d = pos - centre
    d -= box * np.round(d / box)
    code = (d[:, 0] > 0) * 1 + (d[:, 1] > 0) * 2 + (d[:, 2] > 0) * 4
    return np.array([sedov.kinetic_radius(pos[code == k], vel[code == k], mass[code == k],
                                          centre, box, gamma) for k in range(8)])


def run(method, n, t_end=0.04, sets=(), verbose=True):
    """One run of the scene with ``method``; returns (numbers, the final simulation)."""
    r = S.load("sedov-feedback", [f"ic.n={n}", f"effects.feedback.method={method}",
                                  f"run.t_end={t_end}", *sets])
    sim, q = S.build(r)
    e = sim.energy()
    c0 = e["total"] - e["injected"]
    E = q["effects"]["feedback"]["energy"]
    worst = 0.0
    wall0 = time.time()
    while sim.t < t_end * (1 - 1e-12):
        sim.step() if sim.blocks is not None else sim.step(min(sim.timestep(), t_end - sim.t))
        if sim.synchronised:
            e = sim.energy()
            worst = max(worst, abs(e["total"] - e["injected"] - c0) / E)
            if verbose:
                print(f"  {method} t = {sim.t:.4f} step {sim.step_count} energy error "
                      f"{(e['total'] - e['injected'] - c0) / E:+.2e}", flush=True)
    wall = time.time() - wall0
    ng = sim.n_gas
    p = sim.particles
    centre = p.pos[ng]                        # the star
    box = sim.box
    RK = sedov.kinetic_radius(p.pos[:ng], p.vel[:ng], p.mass[:ng], centre, box, sim.gamma)
    R0 = float(sedov.shock_radius(t_end, E, 1.0, sim.gamma))
    octs = octant_radii(p.pos[:ng], p.vel[:ng], p.mass[:ng], centre, box, sim.gamma)
    rc, mean, _ = radial_profile(sim)
    Rh = shock_radius(rc, mean)
    e = sim.energy()
    out = {"method": method, "n": n, "t": sim.t, "R_K": RK, "R_K_rel_error": RK / R0 - 1,
           "R_analytic": R0, "R_half": float(Rh), "peak_density": float(mean.max()),
           "octant_R_K": octs.tolist(),
           "anisotropy_spread": float((octs.max() - octs.min()) / octs.mean()),
           "anisotropy_std": float(octs.std() / octs.mean()),
           "energy_error_max": worst,
           "energy_error_end": (e["total"] - e["injected"] - c0) / E,
           "momentum": float(np.linalg.norm(sim.momentum())),
           "steps": sim.step_count,
           "updates": int(sim.blocks.updates) if sim.blocks is not None else sim.step_count * p.n,
           "wall_s": wall}
    return out, sim


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=64000)
    ap.add_argument("--methods", nargs="+", default=["sp", "kf", "pp"], choices=list(NAMES))
    ap.add_argument("--set", action="append", default=[], help="extra scene overrides")
    ap.add_argument("--out", default="experiments/output/sedov_feedback")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, sims = [], {}
    for m in a.methods:
        print(f"sedov-feedback: {m}, N = {a.n}", flush=True)
        row, sim = run(m, a.n, sets=a.set)
        print(json.dumps(row), flush=True)
        rows.append(row)
        sims[m] = sim
        ng = sim.n_gas
        np.savez_compressed(out / f"sedov_feedback_{m}_{a.n}.npz", pos=sim.particles.pos[:ng],
                            vel=sim.particles.vel[:ng], rho=sim.dens.rho, star=sim.particles.pos[ng])
    (out / f"sedov_feedback_{a.n}.json").write_text(json.dumps(rows, indent=1))

    k = len(a.methods)
    fig, axes = plt.subplots(1, k, figsize=(4.6 * k, 4.6), squeeze=False)
    for ax, m in zip(axes[0], a.methods):
        sim = sims[m]
        ng = sim.n_gas
        x = sim.particles.pos[:ng]
        sel = np.abs(x[:, 2] - 0.5) < 0.05
        ax.scatter(x[sel, 0], x[sel, 1], s=0.6, c="k", lw=0)
        ax.set_aspect("equal")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_title(f"{NAMES[m]}")
        ax.set_xlabel("x")
    axes[0][0].set_ylabel("y")
    fig.suptitle(f"Sedov blast by feedback, particles with |z| < 0.05 at t = 0.04, N = {a.n} "
                 "(seed Fig. 3.1)")
    save_figure(fig, out / "sedov_feedback_slices.png", dpi=130)

    fig, axes = plt.subplots(1, k, figsize=(4.6 * k, 4), squeeze=False, sharey=True)
    r = np.linspace(1e-3, 0.5, 500)
    for ax, m, row in zip(axes[0], a.methods, rows):
        rc, mean, _ = radial_profile(sims[m])
        ax.plot(rc, mean, "o", ms=3, label=f"N = {a.n}")
        ax.plot(r, sedov.profile(r, 0.04)[0], "k-", lw=1, label="self-similar")
        ax.set_title(f"{NAMES[m]}: R_K {100 * row['R_K_rel_error']:+.1f} %")
        ax.set_xlabel("r")
        ax.legend(fontsize=8)
    axes[0][0].set_ylabel(r"$\langle\rho\rangle$ (spherical average)")
    fig.suptitle("Sedov blast by feedback at t = 0.04: density against radius (seed Fig. 3.2)")
    save_figure(fig, out / "sedov_feedback_profiles.png", dpi=130)
    print(f"wrote {out}/sedov_feedback_slices.png, sedov_feedback_profiles.png, "
          f"sedov_feedback_{a.n}.json")


if __name__ == "__main__":
    main()
