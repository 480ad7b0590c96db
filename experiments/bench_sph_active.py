"""Cost of sph.estimate for an active subset (individual time steps) per active particle.

A substep of a block-time-step integrator: the particles have drifted by ~1 % of h since the
last full step, whose h is the guess (and the inactive particles' h). For N = 64000 in a
periodic unit cube (Poisson, and a glass tiled from sph.make_glass), N_nb = 50, we time

    sph.estimate(x, m, box=1, h_guess=h, neighbours=True, pairs=True, active=A)

for |A|/N = 1 %, 10 %, 100 %, A scattered (uniformly random) or clustered (the |A| particles
nearest the box centre, a ball), against the all-active call (active=None) in the same
process, runs interleaved, best of --repeat. Reported per set and selection:

    t          wall time of the call (tree build included)
    ratio      (t / |A|) / (t_all / N): cost per active particle relative to the full call
    ratio_nb   the same with the tree build (timed separately, sph.tree.build) taken off both
               calls: the part of the cost that the active subset controls
    ratio_cpu, ratio_cpu_nb   the same from the process CPU time (all threads), which the
               other jobs on a shared machine disturb less than the wall time
    pairs      pairs returned, of which scatter pairs (r_ij >= 2 h_i of the active member)

``--tune`` also times the scattered selections for several values of
sph.smoothing.ALONE_AT_MOST (leaves with at most that many active members walk the tree
per member; the default was chosen from this).

    python experiments/bench_sph_active.py [--n 64000] [--repeat 5] [--threads 2] [--tune]
        [--sets poisson glass]

Writes experiments/output/bench_sph_active.json.

Run from the repository root (so that ``sph`` is this checkout's), numba caches warm after
the first run; ~2 min with --tune.

Measured 2026-12-16 on the 2-core development machine (shared, load ~1.1-1.5 during these
runs), N = 64000, best of 7. t: wall time; ratio: wall per active particle / the
all-active call's; r_cpu: the same in CPU time; rc_nb: CPU with the tree build taken off.

2 threads (the default):        Poisson                        glass
    selection            t [ms] ratio r_cpu rc_nb    t [ms] ratio r_cpu rc_nb
    all (active=None)     212   1     1     1         208   1     1     1
    scattered 1 %         23.0 10.8   7.2   5.0       21.2 10.2   6.9   5.0
    clustered 1 %         16.0  7.6   4.6   2.4       15.4  7.4   4.6   2.7
    scattered 10 %        53.2  2.51  2.24  2.06      47.7  2.29  2.13  1.97
    clustered 10 %        35.7  1.68  1.41  1.21      34.7  1.67  1.41  1.24
    100 % (either)        207-211, ratio 0.97-0.99 (an all-true mask is the full call)
1 thread:
    all (active=None)     410   1                     402   1
    scattered 1 %         22.7  5.5   (no tree 3.4)   22.0  5.5   (3.7)
    clustered 1 %         16.4  4.0   (1.9)           15.0  3.7   (1.9)
    scattered 10 %        87.0  2.12  (1.95)          79.2  1.97  (1.82)
    clustered 10 %        61.8  1.51  (1.32)          61.5  1.53  (1.37)
Tree build 9.1 ms (Poisson), 7.6 ms (glass). Scatter pairs at 10 % scattered: 14 % of the
pairs touching A in the Poisson set (h varies), 0.3 % in the glass.

Reading. The project's target (10 % active: at most 2x per active particle the all-active
cost) is met for the clustered ball (1.5-1.7x wall, 1.4x CPU) and missed narrowly for a
scattered random 10 % (2.0-2.1x at 1 thread, 2.3-2.5x wall / 2.1-2.2x CPU at 2 threads).
The scattered case pays a tree walk per active particle (~140 node and ~210 particle tests,
~4.4 us, the same in tree order or random order: compute-bound, not memory-bound) where the
full call shares one walk among a leaf's members (walk and distances ~1.1 us per particle).
Tried without measurable gain: member distances computed inside the walk (kept), a
branch-free inner loop for it, one shared gather for the active leaves of small tree nodes
(<= 7 %); ALONE_AT_MOST 1-8 are within noise (--tune), 0 (the leaf's box gather for a
single member) is 10-20 % slower. At 1 % the tree build and the O(N) set-up (input checks,
masks, output arrays; ~15 ms CPU, 8-9 ms of it the tree) dominate: about the cost of ~2300
particles of a full call. Wall-time ratios at 2 threads exceed the CPU ratios because those
serial parts weigh more in a small call.
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import time

import numba
import numpy as np

import sph
from sph import smoothing
from sph import tree as sph_tree

N_NB = 50
OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "output",
                   "bench_sph_active.json")


def glass(n):
    """Periodic glass of n points: a glass of n / 8^k points, tiled 2 x 2 x 2 k times."""
    base = n
    while base > 32768:
        assert base % 8 == 0, "n must be a glass size times 8^k"
        base //= 8
    g = sph.make_glass(base, 3, iterations=40, seed=7)
    while len(g) < n:
        g = np.vstack([(g + np.array(s)) / 2 for s in np.ndindex(2, 2, 2)])
    return g


def selections(x, rng):
    """Active index sets: scattered (random) and clustered (a ball around the centre)."""
    n = len(x)
    d = x - 0.5
    order = np.argsort((d ** 2).sum(1), kind="stable")
    out = {}
    for frac in (0.01, 0.1, 1.0):
        k = int(round(frac * n))
        out[f"scattered {frac:.0%}"] = np.sort(rng.choice(n, k, replace=False))
        out[f"clustered {frac:.0%}"] = np.sort(order[:k])
    return out


def timed(f):
    """(wall time, CPU time of the process (all threads), result) of f()."""
    t0, c0 = time.perf_counter(), time.process_time()
    r = f()
    return time.perf_counter() - t0, time.process_time() - c0, r


def run_set(name, x, threads, repeat, tune, rng):
    n = len(x)
    m = np.full(n, 1.0 / n)
    h = sph.estimate(x, m, n_neighbours=N_NB, box=1.0, threads=threads).h
    x = np.mod(x + 0.01 * h[:, None] * rng.standard_normal(x.shape), 1.0)   # a drift
    x[x >= 1.0] = 0.0
    sel = selections(x, rng)

    def call(A):
        return sph.estimate(x, m, n_neighbours=N_NB, box=1.0, h_guess=h, neighbours=True,
                            pairs=True, active=A, threads=threads)

    jobs = {"all (active=None)": None, **sel}
    for A in jobs.values():
        call(A)                                               # compile, warm caches
    gc.collect()
    best = {k: np.inf for k in jobs}
    cpu = {k: np.inf for k in jobs}
    t_tree = c_tree = np.inf
    info = {}
    for _ in range(repeat):
        t, c, _ = timed(lambda: sph_tree.build(x, np.ones(3)))
        t_tree, c_tree = min(t_tree, t), min(c_tree, c)
        for k, A in jobs.items():
            t, c, est = timed(lambda: call(A))
            best[k] = min(best[k], t)
            cpu[k] = min(cpu[k], c)
            if k not in info:
                act = np.ones(n, bool) if est.active is None else est.active
                p = est.pairs
                own = np.where(act[p.i], p.i, p.j)
                other = np.where(act[p.i], p.j, p.i)
                info[k] = {"pairs": int(p.n),
                           "scatter_pairs": int(((p.r >= 2 * est.h[own]) & ~act[other]).sum())}
                del p, own, other, act
            del est     # every call starts without a previous result held (same heap state)
    t_all, c_all = best["all (active=None)"], cpu["all (active=None)"]
    rows = []
    for k, A in jobs.items():
        na = n if A is None else len(A)
        rows.append({"set": name, "selection": k, "n_active": na, "time": best[k],
                     "cpu": cpu[k],
                     "ratio": (best[k] / na) / (t_all / n),
                     "ratio_nb": ((best[k] - t_tree) / na) / ((t_all - t_tree) / n),
                     "ratio_cpu": (cpu[k] / na) / (c_all / n),
                     "ratio_cpu_nb": ((cpu[k] - c_tree) / na) / ((c_all - c_tree) / n),
                     **info[k]})
    tuning = []
    if tune:
        for few in (0, 1, 2, 3, 4, 8):
            smoothing.ALONE_AT_MOST = few
            for k in ("scattered 1%", "scattered 10%", "clustered 10%"):
                call(sel[k])
                c = min(timed(lambda: call(sel[k]))[1] for _ in range(repeat))
                tuning.append({"set": name, "selection": k, "alone_at_most": few,
                               "ratio_cpu": (c / len(sel[k])) / (c_all / n)})
        smoothing.ALONE_AT_MOST = 2
    return rows, tuning, (t_tree, c_tree)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=64000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--sets", nargs="+", default=["poisson", "glass"])
    ap.add_argument("--tune", action="store_true")
    a = ap.parse_args()
    rng = np.random.default_rng(3)
    threads = a.threads or numba.get_num_threads()
    results = {"sph": sph.__file__, "n": a.n, "threads": threads,
               "machine": platform.processor() or platform.machine(),
               "load": os.getloadavg(), "rows": [], "tuning": [], "tree_build": {}}
    for name in a.sets:
        x = rng.random((a.n, 3)) if name == "poisson" else glass(a.n)
        rows, tuning, t_tree = run_set(name, x, threads, a.repeat, a.tune, rng)
        results["rows"] += rows
        results["tuning"] += tuning
        results["tree_build"][name] = t_tree
        print(f"\n{name}, N = {a.n}, {threads} threads, tree build {1e3 * t_tree[0]:.1f} ms "
              f"(cpu {1e3 * t_tree[1]:.1f} ms)")
        print(f"{'selection':16s} {'|A|':>6s} {'t [ms]':>8s} {'cpu [ms]':>8s} {'ratio':>6s} "
              f"{'r_nb':>6s} {'r_cpu':>6s} {'rc_nb':>6s} {'pairs':>8s} {'scatter':>7s}")
        for r in rows:
            print(f"{r['selection'][:16]:16s} {r['n_active']:6d} {1e3 * r['time']:8.1f} "
                  f"{1e3 * r['cpu']:8.1f} {r['ratio']:6.2f} {r['ratio_nb']:6.2f} "
                  f"{r['ratio_cpu']:6.2f} {r['ratio_cpu_nb']:6.2f} {r['pairs']:8d} "
                  f"{r['scatter_pairs']:7d}")
        for r in tuning:
            print(f"  ALONE_AT_MOST = {r['alone_at_most']}: {r['selection']:16s} "
                  f"cpu ratio {r['ratio_cpu']:.2f}")
    results["load_after"] = os.getloadavg()
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w") as f:
        json.dump(results, f, indent=1)
    print(f"\nwrote {OUT}; load {results['load']} -> {results['load_after']}")


if __name__ == "__main__":
    main()
