"""Benchmark: implicit cooling update (x_e lookup + rates + bracketed backward-Euler solve).

1e6 particles of model D (G0 = 1.7, solar), n_H log-uniform in 1e-3..1e3 cm^-3, for
  spread   T log-uniform in 10..1e7 K (far from equilibrium: the worst case)
  near-eq  T within +-0.1 dex of the equilibrium at each n (a settled ISM)
and steps dt = 0.01 and 1 Myr. Baselines measured in the same process:
  rates    one vectorised evaluation of the rates (ThermalModel.rates, serial numba)
  numpy    one pure-numpy evaluation of the KI02 cooling function (exp, sqrt on 1e6 values)
  kdtree   (with --kdtree) scipy.spatial.cKDTree build + 50-neighbour query on the same
           number of random points (the neighbour search an SPH step needs anyway),
           workers = all cores; ~30 s for 1e6 points on 2 busy cores, hence optional
Times are wall-clock, best of `REPEAT`; ratios are cooling-update time / baseline time.

Run:  python experiments/bench_cooling.py [N] [--kdtree]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hydro.ism import ThermalModel, equilibrium_temperature, implicit_step  # noqa: E402
from hydro.units import MYR  # noqa: E402

REPEAT = 2


def best(f, repeat=REPEAT):
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def main(N=1_000_000, with_kdtree=False):
    import numba
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(42)
    model = ThermalModel("D", G0=1.7)
    n = 10 ** rng.uniform(-3, 3, N)
    T_spread = 10 ** rng.uniform(1, 7, N)
    # warm-up: numba compile / cache load and the x_e table build, serial and parallel kernels
    implicit_step(model, n[:5000], 1e12, T=T_spread[:5000])
    implicit_step(model, n[:10], 1e12, T=T_spread[:10])
    T_eq = equilibrium_temperature(model, n, T_start=1e4)
    T_near = T_eq * 10 ** rng.uniform(-0.1, 0.1, N)

    print(f"N = {N:.0e} particles, numba threads = {numba.get_num_threads()}")
    results = {}
    for label, T0 in (("spread", T_spread), ("near-eq", T_near)):
        for dt_myr in (0.01, 1.0):
            t = best(lambda: implicit_step(model, n, dt_myr * MYR, T=T0))
            results[(label, dt_myr)] = t
            print(f"  cooling update {label:8s} dt = {dt_myr:5.2f} Myr: {t:7.3f} s total, "
                  f"{t / N * 1e9:7.1f} ns per particle per step")

    t_rates = best(lambda: model.rates(n, T_spread))

    def ki_numpy():
        return 2e-26 * (1e7 * np.exp(-1.184e5 / (T_spread + 1e3))
                        + 1.4e-2 * np.sqrt(T_spread) * np.exp(-92.0 / T_spread))
    t_numpy = best(ki_numpy)
    t_kd = None
    if with_kdtree:
        pts = rng.random((N, 3))

        def kdtree():
            tree = cKDTree(pts, boxsize=1.0)
            tree.query(pts, k=50, workers=-1)
        t_kd = best(kdtree, repeat=1)
    print("baselines (same process):")
    print(f"  rates, one vectorised evaluation : {t_rates:7.3f} s ({t_rates / N * 1e9:.1f} ns/particle)")
    print(f"  numpy KI02 cooling function      : {t_numpy:7.3f} s ({t_numpy / N * 1e9:.1f} ns/particle)")
    if t_kd:
        print(f"  cKDTree build + 50-NN query      : {t_kd:7.3f} s ({t_kd / N * 1e9:.1f} ns/particle)")
    print("ratios (cooling update / baseline):")
    for (label, dt_myr), t in results.items():
        kd = f"   / kdtree {t / t_kd:6.3f}" if t_kd else ""
        print(f"  {label:8s} dt = {dt_myr:5.2f} Myr:  / rates {t / t_rates:6.2f}   "
              f"/ numpy {t / t_numpy:7.1f}{kd}")
    return 0


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    sys.exit(main(int(float(args[0])) if args else 1_000_000, "--kdtree" in sys.argv))
