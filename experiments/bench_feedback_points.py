"""The feedback's SPH estimate at the stars (sph.points) at every substep: a k-d tree of all
gas built for it (cKDTree + estimate_at, the code before stop 15) against a search in the
tree the SPH density was computed on (estimate_in_tree with the density's tree, which the
substep builds anyway, with the last reach as first radius and the last candidate level
as the first), and against the same with
a tree of its own (the fallback, e.g. under DTFE), interleaved in one process.

    NUMBA_NUM_THREADS=1 python experiments/bench_feedback_points.py [--n 100000] [--stars 300]

The disk: n gas particles in an exponential disk (R_d = 1 kpc, sech^2 with z_0 = 0.1 kpc)
on circular orbits at 40 km/s with 8 km/s random motions (2 % of them at 200 km/s), and
``--stars`` stars at gas positions moving with the gas; substeps of 40 kyr, a star born
every 10 substeps. Reported: milliseconds per estimate for each, the ratios to the first,
and that all give the same neighbours and densities. Writes
experiments/output/bench_feedback_points.json.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from sph import tree as sph_tree
from sph.points import PointTree, estimate_at, estimate_in_tree

OUT = Path(__file__).parent / "output"
KMS = 1.0227e-3       # km/s in kpc per Myr


def disk(n, rng):
    R = rng.gamma(2.0, 1.0, n)                     # surface density ~ exp(-R/R_d)
    phi = rng.uniform(0, 2 * np.pi, n)
    z = 0.1 * np.arctanh(rng.uniform(-1, 1, n))    # sech^2(z / z_0)
    x = np.stack([R * np.cos(phi), R * np.sin(phi), z], axis=1)
    v = 40.0 * np.stack([-np.sin(phi), np.cos(phi), np.zeros(n)], axis=1)
    v += 8.0 * rng.normal(size=(n, 3))
    hot = rng.random(n) < 0.02
    v[hot] += 200.0 * rng.normal(size=(hot.sum(), 3)) / np.sqrt(3)
    return x, v * KMS


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=100000)
    p.add_argument("--stars", type=int, default=300)
    p.add_argument("--substeps", type=int, default=200)
    p.add_argument("--dt", type=float, default=0.04, help="substep [Myr]")
    a = p.parse_args(argv)
    rng = np.random.default_rng(1)
    x, v = disk(a.n, rng)
    m = np.full(a.n, 1.0)
    src = rng.choice(a.n, a.stars, replace=False)
    sp, sv = x[src].copy(), v[src].copy()
    t = {"kdtree": 0.0, "density_tree": 0.0, "own_tree": 0.0}
    worst = 0.0
    reach = level = None
    for it in range(a.substeps):
        x += v * a.dt
        sp += sv * a.dt
        if it % 10 == 9:                          # a star is born at a gas particle
            j = rng.integers(len(x))
            sp, sv = np.vstack([sp, x[j]]), np.vstack([sv, v[j]])
            reach = None if reach is None else np.append(reach, np.nan)
            level = None if level is None else np.append(level, 0)
        dens_tree = sph_tree.build(x, None)       # what the SPH density builds anyway
        t0 = time.perf_counter()
        ref = estimate_at(sp, PointTree(x), m, 50.0)
        t1 = time.perf_counter()
        e = estimate_in_tree(sp, dens_tree, m, 50.0,
                             radius_guess=None if reach is None else 1.1 * reach,
                             start_level=level)
        t2 = time.perf_counter()
        own = estimate_in_tree(sp, sph_tree.build(x, None), m, 50.0,
                               radius_guess=None if reach is None else 1.1 * reach,
                               start_level=level)
        t3 = time.perf_counter()
        reach, level = e.reach, e.level
        if it > 0:                                 # the first calls compile
            t["kdtree"] += t1 - t0
            t["density_tree"] += t2 - t1
            t["own_tree"] += t3 - t2
        for o in (e, own):
            if not np.array_equal(o.index, ref.index):
                raise SystemExit(f"substep {it}: the tree search's neighbours differ")
            worst = max(worst, float(np.abs(o.rho / ref.rho - 1).max()))
    k = a.substeps - 1
    ms = {key: 1e3 * v / k for key, v in t.items()}
    res = {"n": a.n, "stars": a.stars, "substeps": a.substeps, "ms_per_estimate": ms,
           "ratio_density_tree": t["density_tree"] / t["kdtree"],
           "ratio_own_tree": t["own_tree"] / t["kdtree"], "max_rel_rho_diff": worst}
    print(f"n = {a.n}, {a.stars}-{len(sp)} stars, ms per estimate: cKDTree + estimate_at "
          f"{ms['kdtree']:.2f}, in the density's tree {ms['density_tree']:.2f} (ratio "
          f"{res['ratio_density_tree']:.3f}), in a tree of its own {ms['own_tree']:.2f} "
          f"(ratio {res['ratio_own_tree']:.3f}); max |rho/rho_kdtree - 1| {worst:.1e}")
    OUT.mkdir(exist_ok=True)
    (OUT / "bench_feedback_points.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
