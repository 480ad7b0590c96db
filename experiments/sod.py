"""Sod shock tube in 3D with SPH and DTFE against the exact Riemann solution.

Runs the shipped ``sod`` scene (periodic glass tube 2 x 0.125^2, rho 1 / 0.25, P 1 / 0.1795,
gamma 5/3) to t = 0.2 with each estimator, and compares density, velocity and pressure with
the exact solution (hydro.analytic.riemann) in the window 0.5 < x < 1.6 around the interface at
x = 1, where the waves of the mirrored interface at x = 0 have not arrived.

Outputs (experiments/output/sod/): sod.png (profiles), sod.json (L1 errors, steps, wall times,
energy error). L1 is the mean over particles in the window of |q - q_exact|.

    python experiments/sod.py [--n 20480] [--estimators sph dtfe dtfe:bcc sph:bcc]
        [--set hydro.balsara=true]

``dtfe:bcc`` starts from BCC lattice cubes (``ic.arrangement = "bcc"``, 19456 particles for
--n 20480), the start DTFE sees as uniform, instead of SPH glass cubes.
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
from hydro.analytic import riemann  # noqa: E402

WINDOW = (0.5, 1.6)


def run(estimator, n, t_end=0.2, arrangement="glass", overrides=()):
    r = S.load("sod", [f"ic.n={n}", f"hydro.estimator='{estimator}'", f"run.t_end={t_end}",
                       f"ic.arrangement='{arrangement}'", *overrides])
    sim, q = S.build(r)
    e0 = sim.energy()["total"]
    t0 = time.time()
    sim.run(t_end)
    wall = time.time() - t0
    p = sim.particles
    ic = q["ic"]
    left = (ic["rho_left"], 0.0, ic["p_left"])
    right = (ic["rho_right"], 0.0, ic["p_right"])
    x = p.pos[:, 0]
    sel = (x > WINDOW[0]) & (x < WINDOW[1])
    xi = (x[sel] - 0.5 * ic["length"]) / sim.t
    r_ex, u_ex, p_ex = riemann.sample(left, right, sim.gamma, xi)
    rho, vx, P = sim.dens.rho[sel], p.vel[sel, 0], sim.forces.pressure[sel]
    out = {"estimator": estimator, "arrangement": arrangement, "overrides": list(overrides),
           "n": int(p.n), "steps": sim.step_count, "wall_s": wall,
           "L1_density": float(np.mean(np.abs(rho - r_ex))),
           "L1_velocity": float(np.mean(np.abs(vx - u_ex))),
           "L1_pressure": float(np.mean(np.abs(P - p_ex))),
           "energy_error": float(sim.energy()["total"] / e0 - 1.0),
           "timing": sim.timing}
    prof = {"x": x[sel], "rho": rho, "v": vx, "P": P}
    return out, prof, (left, right, sim.gamma, sim.t, 0.5 * ic["length"])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=20480, help="gas particles (default 20480)")
    ap.add_argument("--estimators", nargs="+", default=["sph", "dtfe"],
                    help="estimators, each optionally with its start: sph, dtfe, dtfe:bcc, "
                         "sph:bcc (glass cubes, or BCC lattices: ic.arrangement)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override for every run, e.g. --set hydro.balsara=true")
    ap.add_argument("--out", default="experiments/output/sod")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results, profiles = [], {}
    for spec in a.estimators:
        est, _, arrangement = spec.partition(":")
        print(f"sod: {est} on {arrangement or 'glass'}, N = {a.n} ...", flush=True)
        res, prof, exact = run(est, a.n, arrangement=arrangement or "glass", overrides=a.set)
        print(json.dumps({k: v for k, v in res.items() if k != "timing"}), flush=True)
        results.append(res)
        profiles[spec] = prof
    left, right, gamma, t, x0 = exact
    xs = np.linspace(*WINDOW, 1000)
    ex = riemann.sample(left, right, gamma, (xs - x0) / t)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for k, (key, lab) in enumerate([("rho", "density"), ("v", "velocity $v_x$"), ("P", "pressure")]):
        ax = axes[k]
        for spec, c in zip(profiles, ("C0", "C3", "C2", "C1")):
            pr = profiles[spec]
            ax.plot(pr["x"], pr[key], ".", ms=1, alpha=0.3, color=c, label=spec.upper())
        ax.plot(xs, ex[k], "k-", lw=1.2, label="exact")
        ax.set_xlabel("x")
        ax.set_ylabel(lab)
    axes[0].legend(markerscale=10)
    fig.suptitle(f"Sod shock tube, t = {t:.2f}, N = {a.n} (3D periodic glass tube)")
    fig.tight_layout()
    fig.savefig(out / "sod.png", dpi=130)
    (out / "sod.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {out / 'sod.png'} and {out / 'sod.json'}")


if __name__ == "__main__":
    main()
