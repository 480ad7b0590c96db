"""Accuracy versus cost of the density estimators on fields with a known density.

Fields (experiments/fields.py; unit periodic box, total mass 1, equal masses):

    uniform   Poisson and glass        sheet     Poisson and glass (Gaussian, sigma 0.03)
    filament  Poisson and glass        clumps    Poisson (16 clumps, peak/background 1e4)

sampled with N = 10000, 65536, 262144 (``--n``; ``--quick``: 4096 and 8192). Glass sets are
hydro.ic.glass glasses (cached in $HYDRO_CACHE_DIR) mapped through the profile's inverse CDF,
exactly as fields.sample does; to keep the relaxation affordable, N > 65536 uses a glass of
N/8 particles tiled 2 x 2 x 2 (see unit_glass).

Methods, all periodic, timed on the same points in the same process (numba warmed up first):

- sph N_nb   sph.density, gather form rho_i = sum_j m_j W(r_ij, h_i) (seed eq. 2.3, M4
             spline of support 2h), h_i from the Springel-Hernquist constraint
             (4 pi/3) (2 h_i)^3 rho_i = m_bar N_nb (eq. 2.6, no floor), N_nb in
             (16, 32, 50, 64, 128); grid: sph.Interpolator.density, the scatter sum
             rho(x) = sum_j m_j W(|x - x_j|, h_j) at the cell centres;
- sph-HK50   the Hernquist-Katz symmetrised form rho_i = 1/2 sum_j m_j (W(r_ij, h_i) +
             W(r_ij, h_j)) (eq. 7.2, the seed's ch. 7 estimator) with N_nb = 50, at the
             particles only (its grid interpolant equals sph 50's: the scatter sum does not
             depend on the particle densities);
- pynbody N  pynbody's SPH density (its KD-tree, h = half the distance to the N-th neighbour,
             cubic spline), same N_nb and threads, at the particles only;
- dtfe qhull / dtfe cgal   dtfe.Tessellation(box=1).density, rho_i = 4 m_i / W_i with W_i the
             summed volume of the Delaunay tetrahedra sharing particle i (eqs. 7.3-7.4); grid:
             Tessellation.interpolate of rho, linear in each Delaunay cell (eq. 7.5).

Units: dimensionless (unit box, total mass 1, so rho_true has mean 1); times in seconds.

Errors: median and 90th percentile of |log10(rho / rho_true)| at the particles and at the
cell centres of a 64^3 grid (``--grid``). Times are wall-clock seconds (best of ``--repeat``
for N <= 65536): "t_density" is the estimate at the particles including tree/tessellation,
"t_grid" the interpolation to the grid on top of it.

2D slice test (``--no-2d`` to skip): pydtfe (PyPI, 2D only, open set, unit masses, linear
scipy griddata on a 256^2 node grid) against dtfe in 2D on the same 32768 points (open set,
same nodes; and periodic) and sph in 2D (N_nb = 20, periodic), for a uniform field and a 2D
Gaussian ridge (rho = p(y) with fields' profile), Poisson and glass; errors on the particles
and nodes inside [0.05, 0.95]^2 (the open sets' hull region is left out).

Outputs (experiments/output/accuracy_cost/): rows.json, table.md, error_time_particles.png,
error_time_grid.png, error_time_2d.png.

    python experiments/accuracy_cost.py                # full run (N up to 262144)
    python experiments/accuracy_cost.py --quick        # smoke test, ~1 min
    python experiments/accuracy_cost.py --nnb-large 16 50 128   # fewer N_nb at the largest N
    python experiments/accuracy_cost.py --n 262144 --nnb 16 50 128 --no-2d --append
                                                       # add rows to an earlier run
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fields  # noqa: E402

import dtfe  # noqa: E402
import sph  # noqa: E402

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "output", "accuracy_cost")
CASES = (("uniform", "poisson"), ("uniform", "glass"), ("sheet", "poisson"),
         ("sheet", "glass"), ("filament", "poisson"), ("filament", "glass"),
         ("clumps", "poisson"))
GLASS_SEED = 11
NNB = (16, 32, 50, 64, 128)


# ============================================================================ point sets
def unit_glass(n, ndim=3):
    """A periodic glass of n points in the unit box.

    N <= 65536 (3D) or 8192 (2D): one hydro.ic.glass of n particles (relaxed once, then
    cached in $HYDRO_CACHE_DIR; a new 65536 glass takes a few minutes). Larger N: a glass of
    m = n / k^D particles tiled k^D times (x -> (x + offset) / k), the smallest k in (2, 4)
    with m <= the cap; the tiles are exact translates of each other.
    """
    from hydro.ic import glass
    cap = 65536 if ndim == 3 else 8192
    for k in (1, 2, 4):
        if n % k**ndim == 0 and n // k**ndim <= cap:
            u = glass(n // k**ndim, 1.0, seed=GLASS_SEED, ndim=ndim)
            offs = np.stack(np.meshgrid(*[np.arange(k)] * ndim, indexing="ij"),
                            axis=-1).reshape(-1, ndim)
            x = ((u[None, :, :] + offs[:, None, :]) / k).reshape(-1, ndim)
            x[x >= 1.0] = 0.0
            return x
    raise ValueError(f"no glass tiling for n = {n} (need n / k^{ndim} <= {cap}, k in 1, 2, 4)")


def point_set(name, sampling, n):
    """Positions sampling field ``name``; glass sets map a (tiled) glass through the inverse
    CDF coordinate by coordinate, as fields.sample does for its untiled glass."""
    if sampling == "poisson":
        return fields.sample(name, n, "poisson", seed=n)
    return fields.map_uniform(name, unit_glass(n))


def cell_centres(ng, ndim=3):
    c = (np.arange(ng) + 0.5) / ng
    return np.stack(np.meshgrid(*[c] * ndim, indexing="ij"), axis=-1).reshape(-1, ndim)


# ============================================================================ measuring
def errors(rho, true):
    ok = np.isfinite(rho) & (rho > 0)
    e = np.abs(np.log10(rho[ok] / true[ok]))
    return {"median": float(np.median(e)), "p90": float(np.percentile(e, 90)),
            "bad": int((~ok).sum())}


def timed(f, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def pynbody_rho(x, n_nb, threads):
    """pynbody's SPH density of equal-mass points in the unit periodic box (bench_sph's
    driver, with the neighbour number as an argument)."""
    import bench_sph
    saved = bench_sph.N_NB
    bench_sph.N_NB = int(n_nb)
    try:
        return bench_sph.pynbody_density(x, threads)
    finally:
        bench_sph.N_NB = saved


def warm_up(threads):
    """Compile numba kernels and import pynbody before anything is timed."""
    x = np.random.default_rng(0).random((3000, 3))
    m = np.full(3000, 1 / 3000)
    rho, h = sph.density(x, m, 50, box=1.0, threads=threads)
    sph.estimate(x, m, 50, box=1.0, symmetrized=True, neighbours=False, threads=threads)
    sph.Interpolator(x, m, rho, h, box=1.0, threads=threads).density(x[:10])
    t = dtfe.Tessellation(x, box=1.0)
    t.interpolate(t.density(m), x[:10])
    x2 = x[:, :2].copy()
    rho2, h2 = sph.density(x2, m, 20, box=1.0, threads=threads)
    sph.Interpolator(x2, m, rho2, h2, box=1.0, threads=threads).density(x2[:10])
    t2 = dtfe.Tessellation(x2, box=1.0)
    t2.interpolate(t2.density(m), x2[:10])
    try:
        pynbody_rho(x, 50, threads)
    except Exception as e:  # pragma: no cover - optional reference
        print(f"  pynbody unavailable: {e}")


def run_case(name, sampling, n, a, grid_pts, grid_true, backends, nnbs):
    x = point_set(name, sampling, n)
    m = np.full(n, 1.0 / n)
    true = fields.true_density(name, x)
    rep = a.repeat if n <= 65536 else 1
    base = {"field": name, "sampling": sampling, "n": n, "dim": 3}
    rows = []

    def add(method, family, t_den, rho, t_grid=None, rho_grid=None, **extra):
        r = dict(base, method=method, family=family, t_density=t_den, t_grid=t_grid,
                 particles=errors(rho, true),
                 grid=errors(rho_grid, grid_true) if rho_grid is not None else None, **extra)
        rows.append(r)
        g = r["grid"]
        print(f"    {method:14s} t={t_den:7.3f}s" + (f" +grid {t_grid:6.3f}s" if t_grid else " " * 14)
              + f"  part med/p90 {r['particles']['median']:.3f}/{r['particles']['p90']:.3f}"
              + (f"  grid med/p90 {g['median']:.3f}/{g['p90']:.3f}" if g else ""), flush=True)

    for k in nnbs:
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            t_den, (rho, h) = timed(lambda: sph.density(x, m, k, box=1.0, threads=a.threads), rep)
        t_grid, rg = timed(lambda: sph.Interpolator(x, m, rho, h, box=1.0, threads=a.threads)
                           .density(grid_pts), rep)
        add(f"sph {k}", "sph", t_den, rho, t_grid, rg, n_nb=k, warnings=len(w))
        if k == 50:
            t_s, est = timed(lambda: sph.estimate(x, m, 50, box=1.0, symmetrized=True,
                                                  neighbours=False, threads=a.threads), rep)
            add("sph-HK 50", "sph-HK", t_s, est.rho_sym, n_nb=50)
    if not a.no_pynbody:
        for k in nnbs:
            try:
                t_p, rp = timed(lambda: pynbody_rho(x, k, a.threads), rep)
            except Exception as e:  # pragma: no cover
                print(f"    pynbody failed: {e}")
                break
            add(f"pynbody {k}", "pynbody", t_p, rp, n_nb=k)
    for be in backends:
        holder = {}

        def den():
            t = dtfe.Tessellation(x, box=1.0, backend=be)
            holder["t"] = t
            return t.density(m)
        t_den, rho = timed(den, rep)
        tess = holder["t"]
        t_grid, rg = timed(lambda: tess.interpolate(rho, grid_pts), rep)
        st = {k: v for k, v in tess.stats.items() if not isinstance(v, list)}
        add(f"dtfe {be}", f"dtfe-{be}", t_den, rho, t_grid, rg, backend=be, stats=st)
    return rows


# ============================================================================ 2D slice test
def ridge2d_true(x):
    return fields._p1(x[:, 1])


def set2d(name, sampling, n):
    if sampling == "glass":
        u = unit_glass(n, ndim=2)
    else:
        u = np.random.default_rng(n + 2).random((n, 2))
    x = u.copy()
    if name == "ridge":
        x[:, 1] = fields._inv_cdf1(u[:, 1])
    x = np.mod(x, 1.0)
    x[x >= 1.0] = 0.0
    return x


def run_2d(a):
    """pydtfe against dtfe (2D, same points) and sph (2D) on uniform and ridge fields."""
    import pydtfe
    n, ns = a.n2d, a.nodes2d
    rows = []
    lo, hi = 0.05, 0.95
    xm, ym = np.meshgrid(np.linspace(0, 1, ns), np.linspace(0, 1, ns))   # pydtfe's nodes
    nodes = np.stack([xm.ravel(), ym.ravel()], axis=1)
    inner_nodes = ((nodes > lo) & (nodes < hi)).all(axis=1)
    for name in ("uniform", "ridge"):
        for sampling in ("poisson", "glass"):
            x = set2d(name, sampling, n)
            m = np.full(n, 1.0 / n)
            true = np.ones(n) if name == "uniform" else ridge2d_true(x)
            tnode = np.ones(len(nodes)) if name == "uniform" else ridge2d_true(nodes)
            inner = ((x > lo) & (x < hi)).all(axis=1)
            base = {"field": name + "2d", "sampling": sampling, "n": n, "dim": 2,
                    "nodes": ns * ns, "region": [lo, hi]}
            print(f"  2D {name}/{sampling}, N = {n}", flush=True)

            def add(method, family, t_den, rho, t_grid, rg, **extra):
                r = dict(base, method=method, family=family, t_density=t_den, t_grid=t_grid,
                         particles=errors(rho[inner], true[inner]),
                         grid=errors(rg[inner_nodes], tnode[inner_nodes]), **extra)
                rows.append(r)
                print(f"    {method:16s} t={t_den:6.3f}s +grid {t_grid:6.3f}s  part med/p90 "
                      f"{r['particles']['median']:.3f}/{r['particles']['p90']:.3f}  grid "
                      f"med/p90 {r['grid']['median']:.3f}/{r['grid']['p90']:.3f}", flush=True)
                return r

            # pydtfe does everything in its constructor: tessellation, the per-simplex Python
            # loop for the densities, and scipy griddata (a second triangulation) on the nodes
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                p = pydtfe.Pydtfe(x[:, 0].copy(), x[:, 1].copy(), 0.0, 1.0, 0.0, 1.0,
                                  ns, ns, weights=m.copy())
            t_p = time.perf_counter() - t0
            rho_p = np.asarray(p.densities)          # 3 m / W (weights multiplied in place)
            g_p = np.asarray(p.grid).ravel()
            add("pydtfe (open)", "pydtfe", t_p, rho_p, 0.0, g_p)

            holder = {}

            def den(box):
                t = dtfe.Tessellation(x, box=box)
                holder["t"] = t
                return t.density(m)
            t_o, rho_o = timed(lambda: den(None), a.repeat)
            to = holder["t"]
            t_og, g_o = timed(lambda: to.interpolate(rho_o, nodes), a.repeat)
            ok = inner & np.isfinite(rho_o)
            agree = float(np.max(np.abs(rho_o[ok] / rho_p[ok] - 1)))
            add("dtfe 2D (open)", "dtfe-qhull", t_o, rho_o, t_og, g_o,
                max_rel_diff_vs_pydtfe_inner=agree)
            t_q, rho_q = timed(lambda: den(1.0), a.repeat)
            tq = holder["t"]
            t_qg, g_q = timed(lambda: tq.interpolate(rho_q, nodes), a.repeat)
            add("dtfe 2D (periodic)", "dtfe-qhull", t_q, rho_q, t_qg, g_q)
            t_s, (rho_s, h_s) = timed(lambda: sph.density(x, m, 20, box=1.0, threads=a.threads),
                                      a.repeat)
            t_sg, g_s = timed(lambda: sph.Interpolator(x, m, rho_s, h_s, box=1.0,
                                                       threads=a.threads).density(nodes), a.repeat)
            add("sph 2D 20 (periodic)", "sph", t_s, rho_s, t_sg, g_s, n_nb=20)
            print(f"    dtfe/pydtfe time (density + nodes): "
                  f"{(t_o + t_og) / t_p:.3f}; max |rho_dtfe/rho_pydtfe - 1| inside: {agree:.2e}")
    return rows


# ============================================================================ output
STYLE = {"sph": ("tab:blue", "-"), "sph-HK": ("navy", ""), "pynbody": ("tab:green", "--"),
         "dtfe-qhull": ("tab:red", "-"), "dtfe-cgal": ("tab:orange", "-"),
         "pydtfe": ("purple", "")}
MARKERS = ["o", "s", "^", "D", "v"]


def _colour(r):
    c, _ = STYLE[r["family"]]
    if r["family"] in ("sph", "pynbody") and r["dim"] == 3:
        shade = {16: 0.35, 32: 0.5, 50: 0.7, 64: 0.85, 128: 1.0}.get(r.get("n_nb"), 0.7)
        return matplotlib.colors.to_rgba(c, alpha=shade)
    return c


def _log_axes(ax):
    """Log axes with labels on the decades only (minor labels overlap on short ranges)."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.yaxis.set_minor_formatter(matplotlib.ticker.LogFormatterSciNotation(
        labelOnlyBase=False, minor_thresholds=(2, 0.5)))


def plot_error_time(rows, which, path, title):
    cases = [c for c in CASES if any(r["field"] == c[0] and r["sampling"] == c[1] and
                                     r[which] is not None for r in rows)]
    ns = sorted({r["n"] for r in rows if r["dim"] == 3})
    nc = 4 if len(cases) > 4 else len(cases)
    nr = int(np.ceil(len(cases) / nc))
    fig, axs = plt.subplots(nr, nc, figsize=(4.6 * nc, 4.3 * nr + 0.9), squeeze=False)
    handles = {}
    for ax, (f, s) in zip(axs.ravel(), cases):
        sel = [r for r in rows if r["dim"] == 3 and r["field"] == f and r["sampling"] == s
               and r[which] is not None]
        for method in dict.fromkeys(r["method"] for r in sel):
            rr = sorted([r for r in sel if r["method"] == method], key=lambda r: r["n"])
            t = [r["t_density"] + ((r["t_grid"] or 0.0) if which == "grid" else 0.0) for r in rr]
            y = [r[which]["p90"] for r in rr]
            col = _colour(rr[0])
            ls = STYLE[rr[0]["family"]][1]
            if ls:
                ax.plot(t, y, ls, color=col, lw=1)
            for r, tt, yy in zip(rr, t, y):
                mk = MARKERS[ns.index(r["n"])]
                h = ax.scatter(tt, yy, marker=mk, color=col, s=30, zorder=3,
                               edgecolor="k" if r["family"].startswith("dtfe") else "none",
                               lw=0.5)
                if r["family"] == "dtfe-qhull" or r["method"] in ("sph 50", "pynbody 50"):
                    ax.annotate(f"{r['method'].split()[0]} {r['n'] / 1000:.0f}k" if r["n"] >= 4096
                                else f"{r['n']}", (tt, yy), fontsize=6,
                                xytext=(3, 3), textcoords="offset points")
            handles.setdefault(method, ax.scatter([], [], marker="o", color=col, s=30))
        _log_axes(ax)
        ax.set_xlabel("wall time [s]" + (" (density + grid)" if which == "grid" else ""))
        ax.set_ylabel(r"p90 of $|\log_{10}(\rho/\rho_{\rm true})|$")
        ax.set_title(f"{f}, {s}", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    for ax in axs.ravel()[len(cases):]:
        ax.axis("off")
    for mk, n in zip(MARKERS, ns):
        handles[f"N = {n}"] = plt.Line2D([], [], marker=mk, color="grey", ls="")
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center",
               ncol=min(len(handles), 9), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=12)
    fig.tight_layout(rect=(0, 0.07 if nr > 1 else 0.12, 1, 0.96))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_2d(rows, path):
    sel = [r for r in rows if r["dim"] == 2]
    if not sel:
        return
    cases = list(dict.fromkeys((r["field"], r["sampling"]) for r in sel))
    fig, axs = plt.subplots(1, 2, figsize=(12, 5))
    mk = {c: m for c, m in zip(cases, MARKERS)}
    for ax, which in zip(axs, ("particles", "grid")):
        for r in sel:
            t = r["t_density"] + (r["t_grid"] if which == "grid" else 0.0)
            col = {"pydtfe (open)": "purple", "dtfe 2D (open)": "tab:red",
                   "dtfe 2D (periodic)": "darkred", "sph 2D 20 (periodic)": "tab:blue"}[r["method"]]
            ax.scatter(t, r[which]["p90"], marker=mk[(r["field"], r["sampling"])], color=col, s=40)
        _log_axes(ax)
        ax.set_xlabel("wall time [s]" + (f" (density + {sel[0]['nodes']} nodes)" if which == "grid" else
                                          " (density at the particles)"))
        ax.set_ylabel(r"p90 of $|\log_{10}(\rho/\rho_{\rm true})|$ in $[0.05, 0.95]^2$")
        ax.set_title(f"2D, N = {sel[0]['n']}: {which}", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    hs = [plt.Line2D([], [], marker="o", ls="", color=c) for c in
          ("purple", "tab:red", "darkred", "tab:blue")]
    hs += [plt.Line2D([], [], marker=mk[c], ls="", color="grey") for c in cases]
    labels = ["pydtfe (open)", "dtfe 2D (open)", "dtfe 2D (periodic)", "sph 2D N_nb=20"] + \
        [f"{f}, {s}" for f, s in cases]
    fig.legend(hs, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(rows):
    lines = ["| field | sampling | N | method | median (particles) | p90 (particles) | "
             "median (grid) | p90 (grid) | t density [s] | t grid [s] |",
             "|---|---|---:|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        g = r["grid"]
        lines.append(
            f"| {r['field']} | {r['sampling']} | {r['n']} | {r['method']} | "
            f"{r['particles']['median']:.3f} | {r['particles']['p90']:.3f} | "
            + (f"{g['median']:.3f} | {g['p90']:.3f} | " if g else "- | - | ")
            + f"{r['t_density']:.3f} | " + (f"{r['t_grid']:.3f} |" if r["t_grid"] else "- |"))
    return "\n".join(lines)


def summary(rows):
    """Per (field, sampling, N): DTFE (qhull) p90 against SPH 50 and the best SPH N_nb."""
    lines = ["| field | sampling | N | p90 part. DTFE | p90 part. SPH 50 | best SPH (N_nb) | "
             "p90 grid DTFE | p90 grid SPH 50 | best SPH grid (N_nb) | DTFE/SPH50 time |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    keys = dict.fromkeys((r["field"], r["sampling"], r["n"]) for r in rows if r["dim"] == 3)
    for f, s, n in keys:
        sel = [r for r in rows if (r["field"], r["sampling"], r["n"]) == (f, s, n)]
        d = next((r for r in sel if r["method"] == "dtfe qhull"), None)
        s50 = next((r for r in sel if r["method"] == "sph 50"), None)
        sp = [r for r in sel if r["family"] == "sph"]
        if d is None or s50 is None or not sp:
            continue
        bp = min(sp, key=lambda r: r["particles"]["p90"])
        bg = min(sp, key=lambda r: r["grid"]["p90"])
        lines.append(f"| {f} | {s} | {n} | {d['particles']['p90']:.3f} | "
                     f"{s50['particles']['p90']:.3f} | {bp['particles']['p90']:.3f} ({bp['n_nb']}) | "
                     f"{d['grid']['p90']:.3f} | {s50['grid']['p90']:.3f} | "
                     f"{bg['grid']['p90']:.3f} ({bg['n_nb']}) | "
                     f"{d['t_density'] / s50['t_density']:.1f} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(
        description="Accuracy (|log10 rho/rho_true| at particles and on a grid) versus wall "
                    "time for SPH (several N_nb), pynbody, DTFE (qhull, cgal) on fields with a "
                    "known density, plus a 2D pydtfe comparison.",
        epilog="Outputs: experiments/output/accuracy_cost/{rows.json,table.md,*.png}")
    ap.add_argument("--n", type=int, nargs="+", default=[10000, 65536, 262144],
                    help="particle numbers (default 10000 65536 262144)")
    ap.add_argument("--quick", action="store_true",
                    help="smoke test: N = 4096 8192, grid 32^3, N_nb 16 50, 2D N = 4096")
    ap.add_argument("--nnb", type=int, nargs="+", default=list(NNB),
                    help="SPH neighbour numbers (default 16 32 50 64 128)")
    ap.add_argument("--nnb-large", type=int, nargs="+", default=None,
                    help="N_nb set used at the largest N only (default: same as --nnb)")
    ap.add_argument("--cases", nargs="+", default=None, metavar="FIELD/SAMPLING",
                    help="subset of cases, e.g. sheet/glass clumps/poisson (default: all 7)")
    ap.add_argument("--grid", type=int, default=64, help="grid cells per side (default 64)")
    ap.add_argument("--repeat", type=int, default=2,
                    help="timing repetitions (best of) for N <= 65536 (default 2)")
    ap.add_argument("--threads", type=int, default=numba.get_num_threads(),
                    help="threads for sph and pynbody (default: numba's)")
    ap.add_argument("--no-cgal", action="store_true", help="skip the CGAL backend")
    ap.add_argument("--no-pynbody", action="store_true", help="skip pynbody")
    ap.add_argument("--no-2d", action="store_true", help="skip the 2D pydtfe test")
    ap.add_argument("--n2d", type=int, default=32768, help="2D test particle number (32768)")
    ap.add_argument("--nodes2d", type=int, default=256, help="2D node grid per side (256)")
    ap.add_argument("--out", default=OUT, help="output directory")
    ap.add_argument("--append", action="store_true",
                    help="merge into OUT/rows.json (rows measured again replace the old ones)")
    ap.add_argument("--replot", action="store_true",
                    help="only remake the figures and table.md from OUT/rows.json")
    a = ap.parse_args(argv)
    if a.replot:
        with open(os.path.join(a.out, "rows.json")) as fh:
            saved = json.load(fh)
        write_outputs(saved["rows"], saved["meta"], a.out)
        return
    if a.quick:
        a.n, a.grid, a.nnb, a.n2d, a.nodes2d = [4096, 8192], 32, [16, 50], 4096, 64
    numba.set_num_threads(a.threads)
    os.makedirs(a.out, exist_ok=True)
    cases = CASES if a.cases is None else [tuple(c.split("/")) for c in a.cases]
    backends = ["qhull"] + (["cgal"] if dtfe.cgal_available() and not a.no_cgal else [])
    print(f"[accuracy_cost] N = {a.n}, N_nb = {a.nnb}, grid {a.grid}^3, backends {backends}, "
          f"threads {a.threads}", flush=True)
    t_all = time.perf_counter()
    load_start = [round(v, 2) for v in os.getloadavg()]
    warm_up(a.threads)
    grid_pts = cell_centres(a.grid)
    rows_path = os.path.join(a.out, "rows.json")
    kept = []
    if a.append and os.path.exists(rows_path):
        with open(rows_path) as fh:
            kept = json.load(fh)["rows"]
    rows = []

    def merged():
        """Earlier rows (--append) except those measured again in this run, then this run's."""
        new = {(r["field"], r["sampling"], r["n"], r["dim"], r["method"]) for r in rows}
        return [r for r in kept if (r["field"], r["sampling"], r["n"], r["dim"], r["method"])
                not in new] + rows

    def save(final=False):
        meta = {"threads": a.threads, "grid": a.grid, "n": a.n, "nnb": a.nnb,
                "nnb_large": a.nnb_large, "repeat": a.repeat, "backends": backends,
                "nodes2d": a.nodes2d, "n2d": a.n2d, "appended": bool(kept),
                "glass_seed": GLASS_SEED, "python": platform.python_version(),
                "numpy": np.__version__, "numba": numba.__version__,
                "cpu_count": os.cpu_count(), "load_average_at_start": load_start,
                "load_average_at_end": os.getloadavg(), "complete": final,
                "total_wall_s": time.perf_counter() - t_all}
        with open(rows_path, "w") as fh:
            json.dump({"meta": meta, "rows": merged()}, fh, indent=1)
        return meta

    for f, s in cases:
        for n in a.n:
            nnbs = a.nnb_large if (a.nnb_large and n == max(a.n)) else a.nnb
            print(f"  {f}/{s}, N = {n}", flush=True)
            rows += run_case(f, s, n, a, grid_pts, fields.true_density(f, grid_pts),
                             backends, nnbs)
            save()            # partial results survive an interrupted run
    if not a.no_2d:
        rows += run_2d(a)
    meta = save(final=True)
    write_outputs(merged(), meta, a.out)
    print(f"[accuracy_cost] wrote {a.out}/rows.json, table.md, error_time_*.png in "
          f"{time.perf_counter() - t_all:.0f} s")


def write_outputs(rows, meta, out):
    """Figures and table.md from the measured rows."""
    order = {c: i for i, c in enumerate(CASES)}
    rows = sorted(rows, key=lambda r: (-r["dim"], order.get((r["field"], r["sampling"]), 99),
                                       r["n"]))
    plot_error_time(rows, "particles", os.path.join(out, "error_time_particles.png"),
                    "p90 density error at the particles versus wall time (3D, periodic)")
    plot_error_time(rows, "grid", os.path.join(out, "error_time_grid.png"),
                    f"p90 density error on a {meta['grid']}^3 grid versus wall time (3D, periodic)")
    plot_2d(rows, os.path.join(out, "error_time_2d.png"))
    la0 = meta.get("load_average_at_start")
    md = ("# Accuracy versus cost\n\nErrors are |log10(rho/rho_true)| (median, 90th "
          f"percentile) at the particles and at {meta['grid']}^3 cell centres; times are "
          f"wall-clock seconds on {meta['threads']} threads (sph, pynbody; DTFE is serial), "
          f"best of {meta['repeat']} for N <= 65536, on {meta['cpu_count']} cores shared with "
          f"other jobs (load average at start {la0}, at end "
          f"{[round(v, 2) for v in meta['load_average_at_end']]}). 2D rows: errors inside "
          f"[0.05, 0.95]^2, grid = {meta.get('nodes2d', 256)}^2 nodes.\n\n"
          "## Summary (DTFE qhull vs SPH)\n\n"
          + summary(rows) + "\n\n## All rows\n\n" + markdown(rows) + "\n")
    with open(os.path.join(out, "table.md"), "w") as fh:
        fh.write(md)
    print()
    print(md)


if __name__ == "__main__":
    main()
