"""Self-gravity in the time loop: a Plummer sphere in equilibrium and the Evrard collapse.

    python experiments/self_gravity.py plummer [--n 10000] [--t-end 25] [--timestepping block]
    python experiments/self_gravity.py evrard  [--n 10000] [--t-end 3]  [--timestepping global]

plummer: the shipped scene (G = M = a = 1, collisionless, softening 0.03, tree theta 0.5):
the 10 / 50 / 90 % Lagrangian radii and the total energy against time; the crossing time
t_cr = (G M)^(-1/2) r_v^(3/2) with the virial radius r_v = 16 a / (3 pi) = 1.70 is 2.22, so
t = 25 is 11 crossing times.

evrard: the shipped scene (Evrard 1988: M = R = G = 1, rho ~ 1/r, u = 0.05 GM/R, SPH with gas
softening h): kinetic, thermal, potential and total energy against time through the bounce,
with the peak thermal energy and its time.

Both write experiments/output/self_gravity/<case>_<timestepping>_n<N>.{json,png} and print a
summary; the energies are taken where all particles are in step (every step for global
steps, every synchronisation point for block steps).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def lagrangian_radii(sim, fractions=(0.1, 0.5, 0.9)):
    p = sim.particles
    c = (p.mass[:, None] * p.pos).sum(axis=0) / p.mass.sum()
    r = np.sqrt(((p.pos - c) ** 2).sum(axis=1))
    order = np.argsort(r)
    cum = np.cumsum(p.mass[order]) / p.mass.sum()
    return [float(r[order][np.searchsorted(cum, f)]) for f in fractions]


def run(case, n, t_end, mode, every):
    from hydro import scene as S
    ov = [f"ic.n={n}", f"run.t_end={t_end}", f"run.timestepping='{mode}'"]
    sim, q = S.build(S.load(case, ov))
    rows = []
    wall0 = time.perf_counter()
    next_t = 0.0
    steps = 0
    while True:
        if sim.synchronised and sim.t >= next_t - 1e-12:
            e = sim.energy()
            row = {"t": sim.t, "kinetic": e["kinetic"], "thermal": e["thermal"],
                   "potential": e["effects"], "total": e["total"], "steps": steps,
                   "wall_s": time.perf_counter() - wall0}
            if case == "plummer":
                row["r10"], row["r50"], row["r90"] = lagrangian_radii(sim)
            rows.append(row)
            next_t += every
        if sim.t >= t_end * (1 - 1e-12):
            break
        if sim.blocks is None:
            sim.step(min(sim.timestep(), t_end - sim.t, max(next_t - sim.t, 1e-300)))
        else:
            sim.step()
        steps += 1
    upd = sim.blocks.updates if sim.blocks is not None else steps * sim.particles.n
    return rows, {"steps": steps, "updates": int(upd), "wall_s": time.perf_counter() - wall0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case", choices=["plummer", "evrard"])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--t-end", type=float, default=None, help="default 25 (plummer), 3 (evrard)")
    ap.add_argument("--timestepping", choices=["global", "block"], default="global")
    ap.add_argument("--every", type=float, default=None, help="sampling interval of the diagnostics")
    args = ap.parse_args(argv)
    t_end = args.t_end or (25.0 if args.case == "plummer" else 3.0)
    every = args.every or (0.5 if args.case == "plummer" else 0.05)
    rows, info = run(args.case, args.n, t_end, args.timestepping, every)
    E0 = rows[0]["total"]
    dE = max(abs(r["total"] / E0 - 1) for r in rows)
    summary = {"case": args.case, "n": args.n, "t_end": t_end,
               "timestepping": args.timestepping, **info, "max_energy_error": dE}
    if args.case == "plummer":
        for k in ("r10", "r50", "r90"):
            summary[f"{k}_max_change"] = max(abs(r[k] / rows[0][k] - 1) for r in rows)
    else:
        k = int(np.argmax([r["thermal"] for r in rows]))
        summary["peak_thermal"] = rows[k]["thermal"]
        summary["peak_thermal_t"] = rows[k]["t"]
    print(json.dumps(summary, indent=1))
    out = HERE / "output" / "self_gravity"
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{args.case}_{args.timestepping}_n{args.n}"
    stem.with_suffix(".json").write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = np.array([r["t"] for r in rows])
    fig, ax = plt.subplots(figsize=(6, 4))
    if args.case == "plummer":
        for k in ("r10", "r50", "r90"):
            ax.plot(t, [r[k] for r in rows], label=k)
        ax.set_ylabel("Lagrangian radius")
        ax.set_yscale("log")
    else:
        for k in ("kinetic", "thermal", "potential", "total"):
            ax.plot(t, [r[k] for r in rows], label=k)
        ax.set_ylabel("energy (G M^2 / R)")
    ax.set_xlabel("t")
    ax.legend()
    ax.set_title(f"{args.case}, N = {args.n}, {args.timestepping} steps")
    fig.tight_layout()
    fig.savefig(stem.with_suffix(".png"), dpi=120)


if __name__ == "__main__":
    main()
