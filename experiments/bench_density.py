"""Benchmarks of the density estimators (issue 2), as ratios against baselines run in the same
process on the same points. Nothing here is asserted; the goals are reported next to the ratios.

Estimators (all lengths and masses dimensionless: unit box, total mass 1, rho_true = 1 for the
uniform sets; times are wall-clock seconds):

- DTFE (seed eqs. 7.3-7.4): rho_i = (D + 1) m_i / W_i, W_i the summed volume of the Delaunay
  tetrahedra having particle i as a vertex; ``dtfe.density(x, m, box=None | 1.0, backend)``.
  Open sets give NaN on the convex hull; periodic sets add the ghost images the circumsphere
  check asks for (dtfe.periodic).
- SPH (seed eqs. 2.3, 2.6): rho_i = sum_j m_j W(r_ij, h_i), M4 spline of support 2 h_i, with
  h_i from the Springel-Hernquist constraint (4 pi / 3) (2 h_i)^3 rho_i = m_bar N_nb, N_nb = 50
  (``sph.density``, periodic, numba threads).
- pynbody's SPH density (PyPI ``pynbody``): its own KD-tree, h_i = half the distance to the
  N_nb-th nearest neighbour, cubic spline; same points, same N_nb, same thread count.

What is measured (best of ``--repeat`` after a warm-up that compiles every numba kernel;
the repetitions of the methods being compared are interleaved, so that the load of other
jobs on this shared 2-core machine falls on both sides of a ratio):

1. overhead   N = 2^18, uniform Poisson and clustered sets (fields.py: Gaussian sheet and
              clumps with contrast 1e4, Poisson sampled):
              t(DTFE open) / t(scipy.spatial.Delaunay(x))              goal <= 1.10
              t(DTFE periodic) / t(Delaunay(x + the ghosts it ended with)), i.e. against the
              bare Qhull run on the same padded vertex set            goal <= 1.10
2. periodic   t(DTFE periodic) / t(DTFE open) at N = 2^18 for the sets of 1, and at N = 32768
              on the Gaussian sheet and filament of fields.py (background 0.1) and on pure
              Gaussian ones (background 0: voids across the whole box, the hard case for
              ghost margins), Poisson and glass sampled                goal <= 1.5
3. cgal       t(backend="cgal") / t(backend="qhull"), open and periodic, with the largest
              |rho_cgal / rho_qhull - 1| (identical up to round-off on non-degenerate input)
4. sph        t(sph.density) / t(pynbody) on uniform Poisson and glass sets at N = 32768 and
              2^18 with 1 and 2 threads, and the accuracy of both: median and 90th percentile
              of |log10(rho / rho_true)| and the mean density (the Poisson bias)
                                                                        goal: ratio < 1 at
                                                                        equal or better error
5. memory     peak resident memory (getrusage ru_maxrss of a fresh subprocess) of
              dtfe.density on 10^6 uniform Poisson points, periodic and open (qhull), and
              periodic with cgal; the baseline after imports and point generation is given
              too                                                       goal < 8 GB

Outputs: experiments/output/bench_density/bench_density.json and bench_density.md (tables
ready for the README). Runtime on 2 cores: ~15 min (``--quick``: N = 32768 / 10^5, ~2 min).

    python experiments/bench_density.py
    python experiments/bench_density.py --quick
    python experiments/bench_density.py --sections overhead memory --repeat 2
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
import warnings

import numba
import numpy as np
from scipy.spatial import Delaunay

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import fields  # noqa: E402

import dtfe  # noqa: E402
import sph  # noqa: E402
from references import pynbody_density  # noqa: E402

OUT = os.path.join(HERE, "output", "bench_density")
SECTIONS = ("overhead", "periodic", "cgal", "sph", "memory")
GLASS_SEED = 11
N_NB = 50


# ============================================================================ point sets
def unit_glass(n):
    """A periodic glass of n points in the unit box: a hydro.ic.glass of m = n / k^3 particles
    (cached in $HYDRO_CACHE_DIR) tiled k^3 times, x -> (x + offset) / k, with the smallest
    power of two k that keeps m <= 32768 (2^18 = 8 tiles of the 32768 glass)."""
    from hydro.ic import glass
    k = 1
    while n // k**3 > 32768:
        k *= 2
    if n % k**3:
        raise ValueError(f"n = {n} is not a multiple of {k ** 3} (glass tiling)")
    u = glass(n // k**3, 1.0, seed=GLASS_SEED)
    offs = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    x = ((u[None, :, :] + offs[:, None, :]) / k).reshape(-1, 3)
    x[x >= 1.0] = 0.0
    return x


def point_set(name, sampling, n, seed=1):
    """Positions of set ``name`` in the unit box.

    uniform, sheet, filament, clumps: experiments/fields.py (profile background 0.1);
    sheet0, filament0: the same Gaussian profiles without background, through the inverse CDF
    of fields._inv_cdf1 with b = 0 (a slab / tube of width sigma = 0.03 and nothing else).
    """
    if sampling == "glass":
        u = unit_glass(n)
    else:
        u = np.random.default_rng(seed).random((n, 3))
    if name in ("sheet0", "filament0"):
        return fields.map_uniform(name[:-1], u, b=0.0)
    if name == "uniform" or sampling != "poisson":
        return fields.map_uniform(name, u)
    return fields.sample(name, n, "poisson", seed=seed)


# ============================================================================ timing
def best_of(fns, repeat):
    """Best wall time of each callable in ``fns`` (dict name -> f), repetitions interleaved.
    Returns ({name: best seconds}, {name: last result})."""
    best = {k: np.inf for k in fns}
    out = {}
    for _ in range(repeat):
        for k, f in fns.items():
            t0 = time.perf_counter()
            out[k] = f()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best, out


def bare_qhull(x):
    """scipy.spatial.Delaunay with the options the dtfe qhull backend uses (scipy's default)."""
    return Delaunay(x)


def dtfe_run(x, m, box, backend="qhull"):
    t = dtfe.Tessellation(x, box=box, backend=backend)
    return t, t.density(m)


def load():
    return [round(v, 2) for v in os.getloadavg()]


def accuracy(rho, true=1.0):
    e = np.abs(np.log10(rho / true))
    return {"median": float(np.median(e)), "p90": float(np.percentile(e, 90)),
            "mean_rho": float(np.mean(rho))}


def warm_up(cgal):
    """Compile (or load from numba's cache) every kernel used below and import pynbody."""
    x = np.random.default_rng(0).random((3000, 3))
    m = np.full(3000, 1 / 3000)
    for box in (None, 1.0):
        dtfe_run(x, m, box)
        if cgal:
            dtfe_run(x, m, box, "cgal")
    for th in (1, 2):
        sph.density(x, m, N_NB, box=1.0, threads=th)
        try:
            pynbody_density(x, th)
        except ImportError:
            pass


# ============================================================================ sections
def overhead_and_cgal(sets, n, repeat, cgal):
    """Sections 1-3 at one N: bare Qhull, DTFE open/periodic, and the cgal backend."""
    rows = []
    for name, sampling in sets:
        x = point_set(name, sampling, n)
        m = np.full(n, 1.0 / n)
        print(f"  {name}/{sampling}, N = {n}", flush=True)
        la = load()
        fns = {"qhull_bare": lambda: bare_qhull(x),
               "dtfe_open": lambda: dtfe_run(x, m, None),
               "dtfe_periodic": lambda: dtfe_run(x, m, 1.0)}
        if cgal:
            fns["cgal_open"] = lambda: dtfe_run(x, m, None, "cgal")
            fns["cgal_periodic"] = lambda: dtfe_run(x, m, 1.0, "cgal")
        t, res = best_of(fns, repeat)
        tess_p, rho_p = res["dtfe_periodic"]
        padded = np.ascontiguousarray(tess_p.vertices)
        tp, _ = best_of({"qhull_bare_padded": lambda: bare_qhull(padded)}, repeat)
        t.update(tp)
        st = tess_p.stats
        row = {"set": name, "sampling": sampling, "n": n, "times_s": t,
               "ghosts": int(st.get("ghosts", len(padded) - n)),
               "ghost_fraction": (len(padded) - n) / n,
               "repair_rounds": st.get("repair_rounds"), "rebuilds": st.get("rebuilds"),
               "periodic_time_tessellate_s": st.get("time_tessellate"),
               "periodic_time_repair_s": st.get("time_repair"),
               "ratio_open_over_bare": t["dtfe_open"] / t["qhull_bare"],
               "ratio_periodic_over_bare_padded": t["dtfe_periodic"] / t["qhull_bare_padded"],
               "ratio_periodic_over_bare_unpadded": t["dtfe_periodic"] / t["qhull_bare"],
               "ratio_periodic_over_open": t["dtfe_periodic"] / t["dtfe_open"],
               "load_average_before": la, "load_average_after": load()}
        if cgal:
            _, rho_co = res["cgal_open"]
            _, rho_cp = res["cgal_periodic"]
            _, rho_o = res["dtfe_open"]
            ok = np.isfinite(rho_o)
            row["ratio_cgal_over_qhull_open"] = t["cgal_open"] / t["dtfe_open"]
            row["ratio_cgal_over_qhull_periodic"] = t["cgal_periodic"] / t["dtfe_periodic"]
            row["cgal_max_rel_diff_open"] = float(np.max(np.abs(rho_co[ok] / rho_o[ok] - 1)))
            row["cgal_max_rel_diff_periodic"] = float(np.max(np.abs(rho_cp / rho_p - 1)))
        print("    " + ", ".join(f"{k} {v:.3f}s" for k, v in t.items()), flush=True)
        print(f"    open/bare {row['ratio_open_over_bare']:.3f}, periodic/bare(padded) "
              f"{row['ratio_periodic_over_bare_padded']:.3f}, periodic/open "
              f"{row['ratio_periodic_over_open']:.3f}, ghosts {row['ghosts']} "
              f"({100 * row['ghost_fraction']:.1f} %)"
              + (f", cgal/qhull open {row['ratio_cgal_over_qhull_open']:.3f} periodic "
                 f"{row['ratio_cgal_over_qhull_periodic']:.3f}, max rel diff "
                 f"{row['cgal_max_rel_diff_periodic']:.1e}" if cgal else ""), flush=True)
        rows.append(row)
    return rows


def periodic_small(n, repeat):
    """Section 2 at N = 32768 on sheets and filaments (with and without background)."""
    rows = []
    for name in ("sheet", "filament", "sheet0", "filament0"):
        for sampling in ("poisson", "glass"):
            x = point_set(name, sampling, n)
            m = np.full(n, 1.0 / n)
            la = load()
            t, res = best_of({"dtfe_open": lambda: dtfe_run(x, m, None),
                              "dtfe_periodic": lambda: dtfe_run(x, m, 1.0)}, repeat)
            tess, rho = res["dtfe_periodic"]
            st = tess.stats
            # circumradius of the largest void simplex touching a particle (box units)
            _, cen, r2, _ = dtfe.geometry.simplex_geometry(tess.vertices, tess.simplices)
            row = {"set": name, "sampling": sampling, "n": n, "times_s": t,
                   "ratio_periodic_over_open": t["dtfe_periodic"] / t["dtfe_open"],
                   "ghosts": int(st.get("ghosts", len(tess.vertices) - n)),
                   "repair_rounds": st.get("repair_rounds"),
                   "max_circumradius": float(np.sqrt(r2.max())),
                   "closure_error": st.get("closure_error"),
                   "load_average_before": la, "load_average_after": load()}
            print(f"  {name}/{sampling}, N = {n}: open {t['dtfe_open']:.3f}s periodic "
                  f"{t['dtfe_periodic']:.3f}s ratio {row['ratio_periodic_over_open']:.3f}, "
                  f"ghosts {row['ghosts']}, max circumradius {row['max_circumradius']:.3f}, "
                  f"sum m/rho - 1 = {st.get('closure_error')}", flush=True)
            rows.append(row)
    return rows


def sph_vs_pynbody(ns, threads_list, repeat):
    """Section 4: sph.density against pynbody on uniform Poisson and glass sets."""
    rows = []
    for n in ns:
        for sampling in ("poisson", "glass"):
            x = point_set("uniform", sampling, n)
            m = np.full(n, 1.0 / n)
            for th in threads_list:
                la = load()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    t, res = best_of({
                        "sph": lambda: sph.density(x, m, N_NB, box=1.0, threads=th),
                        "pynbody": lambda: pynbody_density(x, th)}, repeat)
                rho_s, _ = res["sph"]
                row = {"sampling": sampling, "n": n, "threads": th, "n_nb": N_NB,
                       "times_s": t, "ratio_sph_over_pynbody": t["sph"] / t["pynbody"],
                       "accuracy_sph": accuracy(rho_s),
                       "accuracy_pynbody": accuracy(res["pynbody"]),
                       "load_average_before": la, "load_average_after": load()}
                a_s, a_p = row["accuracy_sph"], row["accuracy_pynbody"]
                print(f"  uniform/{sampling}, N = {n}, {th} thread(s): sph {t['sph']:.3f}s "
                      f"pynbody {t['pynbody']:.3f}s ratio {row['ratio_sph_over_pynbody']:.3f}; "
                      f"p90 |log10| sph {a_s['p90']:.4f} pynbody {a_p['p90']:.4f}; <rho> sph "
                      f"{a_s['mean_rho']:.4f} pynbody {a_p['mean_rho']:.4f}", flush=True)
                rows.append(row)
    return rows


def memory_child(n, backend, periodic):
    """Run in a fresh interpreter: print ru_maxrss (bytes) before and after dtfe.density
    (after a 3000-point warm-up, so the baseline holds the imports and compiled kernels)."""
    w = np.random.default_rng(0).random((3000, 3))
    dtfe.density(w, np.full(3000, 1 / 3000), box=1.0 if periodic else None, backend=backend)
    x = np.random.default_rng(3).random((n, 3))
    m = np.full(n, 1.0 / n)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024   # Linux: KiB
    t0 = time.perf_counter()
    rho = dtfe.density(x, m, box=1.0 if periodic else None, backend=backend)
    dt = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    ok = np.isfinite(rho)
    print(json.dumps({"n": n, "backend": backend, "periodic": periodic, "time_s": dt,
                      "baseline_bytes": base, "peak_bytes": peak,
                      "sum_m_over_rho": float((m[ok] / rho[ok]).sum()),
                      "nan": int((~ok).sum())}))


MEMORY_CASES = ("qhull-periodic", "qhull-open", "cgal-periodic")


def memory(n, cases):
    rows = []
    for case in cases:
        backend, kind = case.split("-")
        periodic = kind == "periodic"
        if backend == "cgal" and not dtfe.cgal_available():
            continue
        la = load()
        t0 = time.perf_counter()
        p = subprocess.run([sys.executable, os.path.abspath(__file__), "--memory-child",
                            str(n), backend, "1" if periodic else "0"],
                           capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            print(f"  memory child failed ({backend}, periodic={periodic}):\n{p.stderr[-2000:]}")
            rows.append({"n": n, "backend": backend, "periodic": periodic,
                         "error": p.stderr[-2000:]})
            continue
        r = json.loads(p.stdout.strip().splitlines()[-1])
        r.update({"peak_GB": r["peak_bytes"] / 1e9, "baseline_GB": r["baseline_bytes"] / 1e9,
                  "bytes_per_particle": (r["peak_bytes"] - r["baseline_bytes"]) / n,
                  "subprocess_wall_s": wall, "load_average_before": la,
                  "load_average_after": load()})
        print(f"  N = {n}, {backend}, {'periodic' if periodic else 'open'}: peak "
              f"{r['peak_GB']:.2f} GB (baseline {r['baseline_GB']:.2f} GB), density "
              f"{r['time_s']:.1f} s", flush=True)
        rows.append(r)
    return rows


# ============================================================================ report
def _fmt(v, d=3):
    return "-" if v is None else f"{v:.{d}f}"


def markdown(res):
    L = [f"# Density benchmarks ({res['meta']['date']})", "",
         f"Wall-clock seconds, best of {res['meta']['repeat']} (interleaved), on "
         f"{res['meta']['cpu_count']} cores shared with other jobs (load average at start "
         f"{res['meta']['load_average_start']}, at end {res['meta']['load_average_end']}). "
         "DTFE and Qhull run on one thread.", ""]
    ov = res.get("overhead", [])
    if ov:
        L += ["## DTFE density time over the bare Qhull tessellation (goal <= 1.10)", "",
              "| set | N | Qhull bare [s] | DTFE open [s] | open / bare | Qhull bare, padded "
              "set [s] | DTFE periodic [s] | periodic / bare padded | periodic / open | ghosts |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in ov:
            t = r["times_s"]
            L.append(f"| {r['set']} ({r['sampling']}) | {r['n']} | {t['qhull_bare']:.2f} | "
                     f"{t['dtfe_open']:.2f} | **{r['ratio_open_over_bare']:.3f}** | "
                     f"{t['qhull_bare_padded']:.2f} | {t['dtfe_periodic']:.2f} | "
                     f"**{r['ratio_periodic_over_bare_padded']:.3f}** | "
                     f"{r['ratio_periodic_over_open']:.3f} | {r['ghosts']} "
                     f"({100 * r['ghost_fraction']:.1f} %) |")
        L.append("")
    ps = res.get("periodic", [])
    if ps or ov:
        L += ["## Periodic over non-periodic DTFE density time (goal <= 1.5)", "",
              "| set | sampling | N | open [s] | periodic [s] | periodic / open | ghosts | "
              "largest circumradius [L] |", "|---|---|---:|---:|---:|---:|---:|---:|"]
        for r in ov:
            t = r["times_s"]
            L.append(f"| {r['set']} | {r['sampling']} | {r['n']} | {t['dtfe_open']:.2f} | "
                     f"{t['dtfe_periodic']:.2f} | **{r['ratio_periodic_over_open']:.3f}** | "
                     f"{r['ghosts']} | - |")
        for r in ps:
            t = r["times_s"]
            L.append(f"| {r['set']} | {r['sampling']} | {r['n']} | {t['dtfe_open']:.3f} | "
                     f"{t['dtfe_periodic']:.3f} | **{r['ratio_periodic_over_open']:.3f}** | "
                     f"{r['ghosts']} | {r['max_circumradius']:.3f} |")
        L += ["", "sheet/filament: fields.py profiles (background 0.1); sheet0/filament0: the "
              "same Gaussians (sigma 0.03) with no background.", ""]
    if ov and "ratio_cgal_over_qhull_open" in ov[0]:
        L += ["## CGAL backend over Qhull (DTFE density, same points)", "",
              "| set | N | cgal open [s] | qhull open [s] | cgal / qhull open | cgal periodic [s] "
              "| qhull periodic [s] | cgal / qhull periodic | max abs(rho_cgal/rho_qhull - 1) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in ov:
            t = r["times_s"]
            L.append(f"| {r['set']} ({r['sampling']}) | {r['n']} | {t['cgal_open']:.2f} | "
                     f"{t['dtfe_open']:.2f} | **{r['ratio_cgal_over_qhull_open']:.3f}** | "
                     f"{t['cgal_periodic']:.2f} | {t['dtfe_periodic']:.2f} | "
                     f"**{r['ratio_cgal_over_qhull_periodic']:.3f}** | "
                     f"{max(r['cgal_max_rel_diff_open'], r['cgal_max_rel_diff_periodic']):.1e} |")
        L.append("")
    sp = res.get("sph", [])
    if sp:
        L += [f"## SPH density (adaptive h, N_nb = {N_NB}) against pynbody (goal: faster at "
              "equal or better accuracy)", "",
              "| set | N | threads | sph [s] | pynbody [s] | sph / pynbody | p90 abs(log10 rho) sph "
              "| p90 pynbody | median sph | median pynbody | mean rho sph | mean rho pynbody |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in sp:
            t, a, b = r["times_s"], r["accuracy_sph"], r["accuracy_pynbody"]
            L.append(f"| uniform ({r['sampling']}) | {r['n']} | {r['threads']} | "
                     f"{t['sph']:.3f} | {t['pynbody']:.3f} | "
                     f"**{r['ratio_sph_over_pynbody']:.3f}** | {a['p90']:.4f} | {b['p90']:.4f} | "
                     f"{a['median']:.4f} | {b['median']:.4f} | {a['mean_rho']:.4f} | "
                     f"{b['mean_rho']:.4f} |")
        L.append("")
    mem = [r for r in res.get("memory", []) if "peak_GB" in r]
    if mem:
        L += ["## Peak memory of the DTFE density (goal < 8 GB at 10^6 particles)", "",
              "| N | backend | box | peak RSS [GB] | baseline [GB] | bytes / particle above "
              "baseline | density time [s] |", "|---:|---|---|---:|---:|---:|---:|"]
        for r in mem:
            L.append(f"| {r['n']} | {r['backend']} | {'periodic' if r['periodic'] else 'open'} "
                     f"| **{r['peak_GB']:.2f}** | {r['baseline_GB']:.2f} | "
                     f"{r['bytes_per_particle']:.0f} | {r['time_s']:.1f} |")
        L.append("")
    return "\n".join(L)


def main(argv=None):
    ap = argparse.ArgumentParser(
        description="Benchmarks of dtfe.density and sph.density as same-process ratios: DTFE "
                    "over bare Qhull (goal <= 1.10), periodic over open DTFE (goal <= 1.5), "
                    "cgal over qhull, sph over pynbody (goal < 1 at equal accuracy) and the "
                    "peak memory of a 10^6-particle DTFE density (goal < 8 GB).",
        epilog="See the module docstring for the exact definitions. Outputs: "
               "experiments/output/bench_density/bench_density.{json,md}.")
    ap.add_argument("--quick", action="store_true",
                    help="small sizes: N = 32768 instead of 2^18 (and 8192 instead of 32768), "
                         "memory at 10^5, repeat 2 (~2 min)")
    ap.add_argument("--n", type=int, default=2**18, help="N of sections 1, 3 (default 2^18)")
    ap.add_argument("--n-small", type=int, default=32768,
                    help="N of the sheet/filament periodic test (default 32768)")
    ap.add_argument("--n-memory", type=int, default=10**6, help="N of the memory test (10^6)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs (3)")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2],
                    help="thread counts for sph and pynbody (default 1 2)")
    ap.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS),
                    help="what to run (default: all; 'cgal' rides on 'overhead')")
    ap.add_argument("--sets", nargs="+", default=["uniform", "sheet", "clumps"],
                    choices=("uniform", "sheet", "filament", "clumps"),
                    help="Poisson-sampled sets of sections 1 and 3 (default uniform sheet "
                         "clumps)")
    ap.add_argument("--memory-cases", nargs="+", default=list(MEMORY_CASES),
                    choices=MEMORY_CASES, help="memory runs (default: all three)")
    ap.add_argument("--no-cgal", action="store_true", help="skip the CGAL backend")
    ap.add_argument("--out", default=OUT, help="output directory")
    ap.add_argument("--memory-child", nargs=3, metavar=("N", "BACKEND", "PERIODIC"),
                    help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.memory_child:
        memory_child(int(a.memory_child[0]), a.memory_child[1], a.memory_child[2] == "1")
        return
    if a.quick:
        a.n, a.n_small, a.n_memory, a.repeat = 32768, 8192, 10**5, 2
    if a.no_cgal:
        a.memory_cases = [c for c in a.memory_cases if not c.startswith("cgal")]
    cgal = dtfe.cgal_available() and not a.no_cgal and "cgal" in a.sections
    os.makedirs(a.out, exist_ok=True)
    t_all = time.perf_counter()
    res = {"meta": {"date": time.strftime("%Y-%m-%d %H:%M"), "n": a.n, "n_small": a.n_small,
                    "n_memory": a.n_memory, "repeat": a.repeat, "threads": a.threads,
                    "sections": a.sections, "cgal": cgal, "cpu_count": os.cpu_count(),
                    "python": platform.python_version(), "numpy": np.__version__,
                    "numba": numba.__version__, "load_average_start": load()}}
    try:
        import pynbody
        res["meta"]["pynbody"] = pynbody.__version__
    except ImportError:
        res["meta"]["pynbody"] = None
    print(f"[bench_density] N = {a.n}, sections {a.sections}, cgal {cgal}, repeat {a.repeat}, "
          f"load {load()}", flush=True)
    def save():
        """Write JSON and markdown after every section (partial results survive a kill)."""
        res["meta"]["load_average_end"] = load()
        res["meta"]["total_wall_s"] = time.perf_counter() - t_all
        with open(os.path.join(a.out, "bench_density.json"), "w") as fh:
            json.dump(res, fh, indent=1)
        md = markdown(res)
        with open(os.path.join(a.out, "bench_density.md"), "w") as fh:
            fh.write(md + "\n")
        return md

    warm_up(cgal)
    if "overhead" in a.sections or "cgal" in a.sections:
        print("overhead / periodic / cgal at N =", a.n, flush=True)
        res["overhead"] = []
        for name in a.sets:
            res["overhead"] += overhead_and_cgal([(name, "poisson")], a.n, a.repeat, cgal)
            save()
    if "periodic" in a.sections:
        print("periodic / open at N =", a.n_small, flush=True)
        res["periodic"] = periodic_small(a.n_small, a.repeat)
        save()
    if "sph" in a.sections:
        if res["meta"]["pynbody"] is None:
            print("pynbody is not installed: skipping the sph section (pip install pynbody)")
        else:
            print("sph vs pynbody", flush=True)
            res["sph"] = sph_vs_pynbody(sorted({a.n_small * (4 if a.quick else 1), a.n}),
                                        a.threads, a.repeat)
            save()
    if "memory" in a.sections:
        print("memory at N =", a.n_memory, flush=True)
        res["memory"] = memory(a.n_memory, a.memory_cases)
    md = save()
    print()
    print(md)
    print(f"[bench_density] wrote {a.out}/bench_density.{{json,md}} in "
          f"{time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
