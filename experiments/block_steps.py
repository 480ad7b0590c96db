"""Block against global time steps on the Sedov blast (scene ``sedov``): the same result, and
what the hierarchy saves.

    python experiments/block_steps.py [--n 32768] [--t-end 0.04] [--threads 1]

Runs the scene three times in one process (global steps; block steps with the Saitoh-Makino
limiter; block steps without it) and reports the kinetic-energy shock radius R_K
(hydro.analytic.sedov.kinetic_radius) against the self-similar solution, the total energy
error, the particle updates (particle steps taken) and the wall time, as ratios to the global
run. Writes experiments/output/block_steps/block_steps.json.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def run(n, t_end, mode, limiter):
    from hydro import scene as S
    from hydro.analytic.sedov import kinetic_radius, shock_radius
    r = S.load("sedov", [f"ic.n={n}", f"run.timestepping='{mode}'", f"run.limiter={limiter}",
                         f"run.t_end={t_end}", "run.snapshot_every=0.01"])
    sim, q = S.build(r)
    E0 = sim.energy()["total"]
    wall0 = time.perf_counter()
    steps = 0
    while sim.t < t_end * (1 - 1e-12):
        sim.step(None if sim.blocks else min(sim.timestep(), t_end - sim.t))
        steps += 1
    wall = time.perf_counter() - wall0
    p = sim.particles
    R = kinetic_radius(p.pos, p.vel, p.mass, np.full(3, 0.5), box=1.0)
    R0 = shock_radius(t_end, q["ic"]["energy"], q["ic"]["density"], sim.gamma)
    return {"mode": mode, "limiter": limiter, "steps": steps,
            "updates": int(sim.blocks.updates if sim.blocks else steps * p.n),
            "R_K": R, "R_K_error": R / R0 - 1, "energy_error": sim.energy()["total"] / E0 - 1,
            "wall_s": wall, "levels": (int(sim.blocks.level.min()), int(sim.blocks.level.max()))
            if sim.blocks else None}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=32768)
    ap.add_argument("--t-end", type=float, default=0.04)
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default all)")
    args = ap.parse_args(argv)
    if args.threads:
        import numba
        numba.set_num_threads(args.threads)
    rows = [run(args.n, args.t_end, "global", "4.0"), run(args.n, args.t_end, "block", "4.0"),
            run(args.n, args.t_end, "block", "'off'")]
    g = rows[0]
    for r in rows:
        r["updates_ratio"] = r["updates"] / g["updates"]
        r["wall_ratio"] = r["wall_s"] / g["wall_s"]
        print(f"{r['mode']:6s} limiter={r['limiter']:6s} steps {r['steps']:5d} updates "
              f"{r['updates']:.3e} ({r['updates_ratio']:.3f}) R_K {r['R_K']:.4f} "
              f"({100 * r['R_K_error']:+.2f} %) dE/E {r['energy_error']:+.2e} wall "
              f"{r['wall_s']:.0f} s ({r['wall_ratio']:.2f})", flush=True)
    out = HERE / "output" / "block_steps"
    out.mkdir(parents=True, exist_ok=True)
    (out / "block_steps.json").write_text(json.dumps({"n": args.n, "t_end": args.t_end,
                                                      "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
