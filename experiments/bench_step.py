"""All-active step timing of the hydro core (issue 3 benchmark) for SPH and DTFE.

One KDK step of hydro.simulation.Simulation with every particle active: the drift, the
estimator's density and Jacobian d rho_j/d x_i (SPH: Springel & Hernquist 2002, seed eqs. 2.6-2.8;
DTFE: seed eqs. 7.3-7.4, 7.9), the one equation of motion (seed eq. 7.7) with the viscosity of
seed eq. 3.4, and the kicks. Reported per estimator and N:

    step wall time t_step [s],
    particle-updates per second            R = N / t_step,
    particle-updates per second per core   R_core = N / t_step / n_threads   (issue 3's metric;
                                           n_threads = numba threads, the process' cores),
    split of t_step from Simulation.timing: "neighbours" (SPH tree, neighbour search and the
    h solve of eq. 2.6; DTFE the periodic Delaunay tessellation), "jacobian" (the rest of the
    estimator: rho from the tessellation, d rho/dx rows, viscosity pairs), "forces" (eq. 7.7 and
    the viscosity sums), "integrate" (kicks, drift, wrap, flip correction), "other" (the rest),
    step / bare Qhull                      t_step over one scipy.spatial.Delaunay of the same
                                           N positions in the same process (a load-independent
                                           ratio; DTFE cannot beat ~1.3 of it with Qhull).

"dtfe-cgal" runs DTFE with the CGAL tessellation backend (pip install cgal; same simplices),
"dtfe-tetgen" with TetGen's (pip install tetgenpy; same simplices).

Particles: N = 64000 is 2^3 copies of the cached 8000-particle SPH glass (seed 0), N = 262144
(--big) 2^3 copies of the 32768-particle glass (seed 11), each scaled into the unit box: a
periodic glass tiled periodically is a glass of the same density noise (~1 %), and no new
relaxation is needed. Other N use hydro.ic.glass(N). DTFE runs on the same particles. rho = 1,
uniform entropy (P = 1, c = 1.29), random velocities of rms 0.05 c so the viscosity branch
runs. numba is warmed up on a small set first; then one untimed step, then ``--steps`` timed
steps (the mean is reported, and the min).

PySPH (--pysph): if ``pysph`` imports in this venv, its Sedov example
(pysph.examples.gas_dynamics.sedov: 2D, particles from its bundled ndspmhd initial conditions,
its own scheme and integrator, OpenMP) is run for 1 and 1 + k steps (the difference gives the
per-step time without start-up and code generation), and our 3D SPH Sedov blast
(hydro.ic.sedov_blast) at the same N: a comparison of per-particle step cost at equal N, not of
equal physics (2D vs 3D neighbour counts differ). Otherwise the JSON records why not
(--pysph-install-timeout tries ``pip install pysph`` first; --pysph-note records an earlier try).

Outputs (experiments/output/bench_step/): bench_step.json and bench_step.md (markdown table).

    HYDRO_CACHE_DIR=/tmp/dev/cache python experiments/bench_step.py [--big] [--steps 3]
        [--estimators sph dtfe] [--n 64000 ...] [--pysph]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np
from scipy.spatial import Delaunay

from hydro.ic import glass, sedov_blast
from hydro.particles import Particles
from hydro.simulation import Simulation

TILES = {64000: (8000, 0, 2), 262144: (32768, 11, 2)}    # N: (glass n, seed, copies per side)
PHASES = ("neighbours", "jacobian", "forces", "integrate", "effects")


def bench_positions(n):
    """Glass positions of n particles in the unit box (tiled cached glass where possible)."""
    if n in TILES:
        m, seed, k = TILES[n]
        unit = glass(m, 1.0, seed=seed)
        offs = np.stack(np.meshgrid(*[np.arange(k)] * 3, indexing="ij"), -1).reshape(-1, 3)
        return np.mod((unit[None, :, :] + offs[:, None, :]).reshape(-1, 3) / k, 1.0)
    return glass(n, 1.0, seed=0)


def make_particles(x, seed=0):
    n = len(x)
    v = 0.05 * np.sqrt(5.0 / 3.0) * np.random.default_rng(seed).standard_normal((n, 3)) / np.sqrt(3)
    return Particles(x, v, 1.0 / n, 1.0)


def warm_up(estimators):
    """Compile (or load from numba's cache) every kernel on a small set."""
    x = glass(512, 1.0, seed=0)
    for est in estimators:
        name, params = VARIANTS[est]
        sim = Simulation(make_particles(x), name, box=1.0, estimator_params=params)
        for _ in range(2):
            sim.step()


def time_steps(sim, steps):
    sim.compute()
    sim.step()                                   # untimed: h guesses, caches, first-touch
    for k in sim.timing:
        sim.timing[k] = 0.0
    walls = []
    for _ in range(steps):
        t0 = time.perf_counter()
        sim.step()
        walls.append(time.perf_counter() - t0)
    return walls


VARIANTS = {"sph": ("sph", None), "dtfe": ("dtfe", None),
            "dtfe-cgal": ("dtfe", {"backend": "cgal"}),
            "dtfe-tetgen": ("dtfe", {"backend": "tetgen"})}


def qhull_baseline(x, repeats=2):
    """Bare scipy.spatial.Delaunay (Qhull) on the same N positions, best of ``repeats``."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        Delaunay(x)
        best = min(best, time.perf_counter() - t0)
    return best


def bench(est, n, steps, threads):
    x = bench_positions(n)
    name, params = VARIANTS[est]
    sim = Simulation(make_particles(x), name, box=1.0, estimator_params=params)
    walls = time_steps(sim, steps)
    t_qhull = qhull_baseline(x)
    t_step = float(np.mean(walls))
    split = {k: sim.timing[k] / steps for k in PHASES}
    split["other"] = t_step - sum(split.values())
    info = sim.dens.info
    row = {"estimator": est, "n": n, "steps_timed": steps, "t_step_s": t_step,
           "t_step_min_s": float(np.min(walls)), "updates_per_s": n / t_step,
           "updates_per_s_per_core": n / t_step / threads, "threads": threads,
           "split_s": split, "split_frac": {k: v / t_step for k, v in split.items()},
           "dt": float(sim.timestep()),
           "mean_neighbours": info.get("mean_neighbours"),
           "viscosity_pairs": int(sim.dens.pairs.n),
           "jacobian_entries": int(sim.dens.jacobian.col.size),
           "qhull_baseline_s": t_qhull, "step_over_qhull": t_step / t_qhull}
    print(f"{est} N={n}: {t_step:.3f} s/step (min {np.min(walls):.3f}), "
          f"{row['updates_per_s_per_core']:.3g} updates/s/core, {t_step / t_qhull:.2f} x bare "
          f"Qhull; split "
          + ", ".join(f"{k} {v:.3f}" for k, v in split.items()), flush=True)
    return row


# ------------------------------------------------------------------------------ PySPH
PYSPH_SNIPPET = r"""
import sys, time, json
from pysph.examples.gas_dynamics import sedov
app = sedov.SedovPointExplosion(fname='pysph_sedov')
app.run(['--max-steps', '%(steps)d', '--disable-output', '-q', '--openmp'] if %(openmp)s
        else ['--max-steps', '%(steps)d', '--disable-output', '-q'])
pa = app.particles[0]
print(json.dumps({'n': int(pa.get_number_of_particles())}))
"""


def pysph_status():
    try:
        import pysph  # noqa: F401
        return True, getattr(pysph, "__version__", "?")
    except Exception as e:        # not installed or broken build
        return False, f"{type(e).__name__}: {e}"


def try_install_pysph(timeout):
    """``pip install pysph`` into this interpreter's environment, with a time limit."""
    t0 = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, "-m", "pip", "install", "pysph"], capture_output=True,
                           text=True, timeout=timeout)
        tail = (r.stdout + r.stderr).strip().splitlines()[-3:]
        return {"returncode": r.returncode, "wall_s": time.perf_counter() - t0, "tail": tail}
    except subprocess.TimeoutExpired:
        return {"returncode": None, "wall_s": time.perf_counter() - t0,
                "tail": [f"timed out after {timeout} s (building the wheel from the sdist)"]}


def run_pysph(steps, openmp, workdir):
    """Wall time of PySPH's Sedov example for `steps` and for 1 step (difference: per step).

    A first, untimed 1-step run generates and compiles PySPH's kernels (~20 s); the timed
    runs reuse them from its cache, so the difference holds no start-up or code generation."""
    out = {}
    for k in (1, 1, 1 + steps):
        code = PYSPH_SNIPPET % {"steps": k, "openmp": openmp}
        env = dict(os.environ, OMP_NUM_THREADS=str(numba.get_num_threads()))
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", code], cwd=workdir, capture_output=True,
                           text=True, timeout=1800, env=env)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            return {"error": (r.stderr or r.stdout)[-2000:]}
        last = [ln for ln in r.stdout.splitlines() if ln.startswith("{")]
        out[k] = (wall, json.loads(last[-1])["n"] if last else None)
    (w1, n), (w2, _) = out[1], out[1 + steps]
    return {"n": n, "steps": steps, "openmp": openmp, "wall_1_step_s": w1,
            f"wall_{1 + steps}_steps_s": w2, "t_step_s": (w2 - w1) / steps}


def run_ours_sedov(n, steps):
    p, box = sedov_blast(n, seed=0, n_inject=1)
    sim = Simulation(p, "sph", box=box)
    walls = time_steps(sim, steps)
    return {"n": n, "steps": steps, "t_step_s": float(np.mean(walls)),
            "split_s": {k: sim.timing[k] / steps for k in PHASES}}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[64000])
    ap.add_argument("--big", action="store_true", help="also N = 262144")
    ap.add_argument("--steps", type=int, default=3, help="timed steps per run")
    ap.add_argument("--estimators", nargs="+", choices=tuple(VARIANTS),
                    default=["sph", "dtfe"], help="dtfe-cgal, dtfe-tetgen: DTFE with the CGAL or TetGen backend")
    ap.add_argument("--pysph", action="store_true", help="also time PySPH's Sedov example")
    ap.add_argument("--pysph-steps", type=int, default=50)
    ap.add_argument("--pysph-install-timeout", type=float, default=0.0,
                    help="first try `pip install pysph` for at most this many seconds (0: don't)")
    ap.add_argument("--pysph-note", default="", help="free text recorded with the PySPH result "
                    "(e.g. the outcome of an earlier install attempt)")
    ap.add_argument("--out", default="experiments/output/bench_step")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    ns = list(a.n) + ([262144] if a.big and 262144 not in a.n else [])
    threads = numba.get_num_threads()
    meta = {"threads": threads, "cpu_count": os.cpu_count(), "numba": numba.__version__,
            "numpy": np.__version__, "python": platform.python_version(),
            "load_average_at_start": list(os.getloadavg())}
    t0 = time.perf_counter()
    warm_up(a.estimators)
    meta["warm_up_s"] = time.perf_counter() - t0
    rows = [bench(est, n, a.steps, threads) for n in ns for est in a.estimators]
    result = {"meta": meta, "rows": rows}
    if a.pysph:
        result["pysph"] = {"note": a.pysph_note}
        if a.pysph_install_timeout > 0 and not pysph_status()[0]:
            result["pysph"]["install"] = try_install_pysph(a.pysph_install_timeout)
        ok, ver = pysph_status()
        result["pysph"].update({"available": ok, "version_or_error": ver})
        if ok:
            wd = out / "pysph_work"
            wd.mkdir(exist_ok=True)
            r = run_pysph(a.pysph_steps, True, wd)
            result["pysph"]["sedov"] = r
            print("pysph sedov:", r, flush=True)
            if r.get("n"):
                result["pysph"]["ours_sedov_sph"] = run_ours_sedov(r["n"], a.steps)
                print("ours sedov:", result["pysph"]["ours_sedov_sph"], flush=True)
    meta["load_average_at_end"] = list(os.getloadavg())
    for r in rows:
        r["load_average_at_end"] = meta["load_average_at_end"]
    path = out / "bench_step.json"
    if path.exists():          # keep earlier rows of other (estimator, N); earlier PySPH result
        old = json.loads(path.read_text())
        new = {(r["estimator"], r["n"]) for r in rows}
        rows[:0] = [r for r in old.get("rows", []) if (r["estimator"], r["n"]) not in new]
        rows.sort(key=lambda r: (r["n"], r["estimator"] != "sph"))
        if "pysph" not in result and "pysph" in old:
            result["pysph"] = old["pysph"]
        result["earlier_meta"] = old.get("meta")
    path.write_text(json.dumps(result, indent=1))
    lines = ["| estimator | N | step [s] | updates/s | updates/s/core | neighbours/tess. | "
             "density+Jacobian | forces | integrate | other | step / bare Qhull |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        s = r["split_s"]
        lines.append(f"| {r['estimator'].upper()} | {r['n']} | {r['t_step_s']:.3f} | "
                     f"{r['updates_per_s']:.3g} | {r['updates_per_s_per_core']:.3g} | "
                     f"{s['neighbours']:.3f} ({100 * s['neighbours'] / r['t_step_s']:.0f} %) | "
                     f"{s['jacobian']:.3f} ({100 * s['jacobian'] / r['t_step_s']:.0f} %) | "
                     f"{s['forces']:.3f} ({100 * s['forces'] / r['t_step_s']:.0f} %) | "
                     f"{s['integrate']:.3f} | {s['other'] + s['effects']:.3f} | "
                     + (f"{r['step_over_qhull']:.2f} |" if "step_over_qhull" in r else "- |"))
    lines.append("")
    loads = ", ".join(f"{r['estimator']} {r['n']}: {r.get('load_average_at_end', [np.nan])[0]:.1f}"
                      for r in rows)
    lines.append(f"{threads} numba threads on {os.cpu_count()} cores; mean of the timed steps "
                 f"(steps_timed in the JSON) after one untimed step; 1-min load average at the "
                 f"end of each run ({loads})"
                 + ("; other jobs shared the 2 cores." if max(
                     r.get("load_average_at_end", [0.0])[0] for r in rows) > 2.5 else ".")
                 + " Step / bare Qhull: the step time over one scipy.spatial.Delaunay of the "
                 "same N positions, timed in the same process.")
    if "pysph" in result:
        ps = result["pysph"]
        if not ps["available"]:
            lines.append(f"\nPySPH: not available ({ps['version_or_error']}). {ps['note']}")
        elif "error" in ps.get("sedov", {}):
            lines.append("\nPySPH: installed but its Sedov example failed: "
                         + ps["sedov"]["error"].strip().splitlines()[-1])
        else:
            r, o = ps["sedov"], ps["ours_sedov_sph"]
            lines.append(f"\nSedov at N = {r['n']}: PySPH {ps['version_or_error']} "
                         f"{r['t_step_s']:.3f} s/step (OpenMP, {threads} threads), "
                         f"ours (SPH) {o['t_step_s']:.3f} s/step.")
    (out / "bench_step.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
