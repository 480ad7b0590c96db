"""The Kelvin-Helmholtz test of McNally, Lyra & Passy (2012) with SPH and DTFE at three
resolutions: the mode amplitude M(t) against linear theory, and the density field.

Runs the shipped ``kelvin-helmholtz`` scene (2D periodic unit square, smoothed layers rho 1/2,
v_x +-0.5, L = 0.025, seed v_y = 0.01 sin(4 pi x), triangular lattice with masses m = rho/N)
for each estimator and points-per-row n_x, records M(t) (hydro.analytic.kelvin_helmholtz, the
paper's eqs. 6-9, volume weights m/rho) at every step, and fits the growth rate of ln M over
0.4 <= t <= 0.9 (``window_rate``). The reference is the linear eigenvalue of this profile,
Re(sigma) = 2.832 (``growth_rate``).

Outputs (experiments/output/kelvin_helmholtz/): kh_amplitude.png (M(t), all runs, and the
linear-theory slope), kh_density.png (density at t = 0.5, 1, 1.5, 2 for each run), kh.json
(per run: N, steps, wall time, M at t = 0.5, 1, 1.5, 2, the rate, energy error, the curve
M(t); written after each run).

    python experiments/kelvin_helmholtz.py [--nx 64 128 256] [--estimators sph dtfe]
        [--t-end 2.0] [--set hydro.alpha=0.1 --set hydro.beta=0.2]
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
from hydro.analytic import kelvin_helmholtz as KH  # noqa: E402
from hydro.ic import hex_rows  # noqa: E402

TIMES = (0.5, 1.0, 1.5, 2.0)


def window_rate(t, M, t0=0.4, t1=0.9):
    """Slope of ln M over t0 <= t <= t1 (inside linear theory's linear phase: the seed's
    transient is over by t0 and a mode at rate 2.83 from M ~ 0.008 stays below 0.1 at t1)."""
    t, M = np.asarray(t), np.asarray(M)
    s = (t >= t0) & (t <= t1)
    return float(np.polyfit(t[s], np.log(M[s]), 1)[0]) if s.sum() > 3 else float("nan")


def run(estimator, n_x, t_end, overrides=(), log_every=200, partial=None):
    n = n_x * hex_rows(n_x)
    r = S.load("kelvin-helmholtz", [f"ic.n={n}", f"hydro.estimator='{estimator}'",
                                    f"run.t_end={t_end}", *overrides])
    sim, _ = S.build(r)
    p = sim.particles
    e0 = sim.energy()["total"]
    ts, Ms, fields = [0.0], [KH.mode_amplitude(p.pos, p.vel, p.mass / sim.dens.rho)], {}
    todo = [t for t in TIMES if t <= t_end + 1e-12]
    t0 = time.time()
    while sim.t < t_end - 1e-12:
        target = min([t_end] + todo[:1])
        sim.step(min(sim.timestep(), target - sim.t))
        ts.append(sim.t)
        Ms.append(KH.mode_amplitude(p.pos, p.vel, p.mass / sim.dens.rho))
        if todo and abs(sim.t - todo[0]) < 1e-9:
            fields[todo.pop(0)] = (p.pos.copy(), sim.dens.rho.copy())
        if sim.step_count % log_every == 0:
            print(f"  {estimator} n_x={n_x}: step {sim.step_count}, t = {sim.t:.3f}, "
                  f"M = {Ms[-1]:.4f}, {time.time() - t0:.0f} s", flush=True)
            if partial is not None:       # what a run cut short leaves: M(t) so far
                partial.write_text(json.dumps({"estimator": estimator, "n_x": n_x,
                                               "overrides": list(overrides),
                                               "wall_s": time.time() - t0,
                                               "steps": sim.step_count,
                                               "curve": {"t": ts, "M": Ms}}))
    wall = time.time() - t0
    at = {f"{t:g}": float(np.interp(t, ts, Ms)) for t in TIMES if t <= t_end + 1e-12}
    out = {"estimator": estimator, "n_x": n_x, "overrides": list(overrides), "n": int(p.n),
           "steps": sim.step_count,
           "wall_s": wall, "M_at": at, "rate_0.4_0.9": window_rate(ts, Ms),
           "energy_error": float(sim.energy()["total"] / e0 - 1.0), "timing": sim.timing}
    every = max(1, len(ts) // 1000)
    out["curve"] = {"t": ts[::every], "M": Ms[::every]}
    if partial is not None:
        partial.unlink(missing_ok=True)
    return out, np.array(ts), np.array(Ms), fields


def profile_rate(overrides) -> float:
    """Linear theory's growth rate of the profile these scene overrides give (the scene's
    own resolution of the ic.* layer keys and hydro.gamma, so any spelling --set accepts)."""
    r = S.load("kelvin-helmholtz", list(overrides))
    layers = {k: float(r["ic"][k]) for k in ("rho_1", "rho_2", "u_1", "u_2", "smoothing",
                                            "pressure")}
    return KH.growth_rate(gamma=float(r["hydro"]["gamma"]), **layers).real


def plot_amplitudes(runs, sigma, path, title):
    """M(t) of each run (dicts of kh.json) against linear theory's slope."""
    fig, ax = plt.subplots(figsize=(7, 5))
    styles = {"sph": "-", "dtfe": "--"}
    nxs = sorted({r["n_x"] for r in runs})
    colours = dict(zip(nxs, ("C0", "C1", "C2", "C3", "C4")))
    variants = sorted({" ".join(r.get("overrides", [])) for r in runs} - {""})
    shade = {v: f"C{5 + k % 5}" for k, v in enumerate(variants)}   # one colour per override
    for r in runs:
        low = f" {' '.join(r['overrides'])}" if r.get("overrides") else ""
        low += " (cut short)" if r.get("partial") else ""
        ax.semilogy(r["curve"]["t"], r["curve"]["M"], styles.get(r["estimator"], ":"),
                    color=shade.get(" ".join(r.get("overrides", [])), colours[r["n_x"]]),
                    lw=0.8 if r.get("overrides") else 1.6,
                    label=f"{r['estimator'].upper()} n_x = {r['n_x']}{low}")
    tt = np.linspace(0.2, 1.0, 10)
    ax.semilogy(tt, 0.008 * np.exp(sigma * (tt - 0.2)), "k:", lw=2,
                label=f"linear theory, rate {sigma:.3f}")
    ax.set_xlabel("t")
    ax.set_ylabel("mode amplitude M (McNally et al. 2012, eqs. 6-9)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def density_image(pos, rho, bins):
    """Mean particle density in bins x bins pixels of the unit square (NaN where empty)."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    num, _, _ = np.histogram2d(pos[:, 0], pos[:, 1], (edges, edges), weights=rho)
    cnt, _, _ = np.histogram2d(pos[:, 0], pos[:, 1], (edges, edges))
    with np.errstate(invalid="ignore", divide="ignore"):
        return (num / cnt).T


def plot_fields(fields, path):
    """Density images, one row per run, one column per time: fields[(est, n_x)][t] = (pos,
    rho)."""
    keys = list(fields)
    times = sorted({t for f in fields.values() for t in f})
    if not keys or not times:
        return
    fig, axes = plt.subplots(len(keys), len(times), figsize=(2.6 * len(times),
                             2.6 * len(keys)), squeeze=False)
    for r_, key in enumerate(keys):
        for c_, t in enumerate(times):
            ax = axes[r_, c_]
            if t in fields[key]:
                pos, rho = fields[key][t]
                img = density_image(pos, rho, max(8, key[1] // 2))
                ax.imshow(img, origin="lower", extent=(0, 1, 0, 1), vmin=0.9, vmax=2.1,
                          cmap="viridis", interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r_ == 0:
                ax.set_title(f"t = {t:g}")
            if c_ == 0:
                ax.set_ylabel(f"{key[0].upper()} n_x = {key[1]}")
    fig.suptitle("Kelvin-Helmholtz: density (colour 0.9-2.1, mean per pixel of n_x/2 per side)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def load_fields(d):
    """fields_<est>_<nx>.npz of a folder, as plot_fields wants them."""
    out = {}
    for f in sorted(d.glob("fields_*.npz")):
        _, est, nx = f.stem.split("_")
        z = np.load(f)
        out[(est, int(nx))] = {float(k[4:]): (z[k], z["rho_" + k[4:]])
                               for k in z.files if k.startswith("pos_")}
    return out


def combine(dirs, out):
    runs = [r for d in dirs if (d / "kh.json").exists()
            for r in json.loads((d / "kh.json").read_text())]
    for d in dirs:                  # runs cut short: their curve so far
        for f in sorted(d.glob("partial_*.json")):
            r = json.loads(f.read_text())
            r.update(partial=True, n=None, energy_error=float("nan"),
                     M_at={f"{t:g}": float(np.interp(t, r["curve"]["t"], r["curve"]["M"]))
                           for t in TIMES if t <= r["curve"]["t"][-1]})
            runs.append(r)
    for r in runs:
        r.setdefault("rate_0.4_0.9", window_rate(r["curve"]["t"], r["curve"]["M"]))
    sigma = runs[0]["rate_linear_theory"]
    plot_amplitudes(runs, sigma, out / "kh_amplitude.png",
                    "Kelvin-Helmholtz: growth of the seeded mode (thin: with overrides)")
    print("| estimator | n_x (N) | viscosity | M(0.5) | M(1) | M(1.5) | M(2) | rate 0.4-0.9 "
          "| theory | steps | wall [s] | energy error |")
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in runs:
        m = r["M_at"]
        cut = f", cut at t = {r['curve']['t'][-1]:.2f}" if r.get("partial") else ""
        print(f"| {r['estimator'].upper()} | {r['n_x']} ({r['n']}{cut}) | "
              f"{' '.join(r.get('overrides', [])) or 'default'} | "
              + " | ".join(f"{m.get(k, float('nan')):.4f}" for k in ("0.5", "1", "1.5", "2"))
              + f" | {r.get('rate_0.4_0.9', float('nan')):.2f} | "
              f"{r.get('rate_linear_theory', float('nan')):.2f} | {r['steps']} | "
              f"{r['wall_s']:.0f} | {r['energy_error']:.1e} |")
    fields = {k: v for d in dirs for k, v in load_fields(d).items()}
    plot_fields(fields, out / "kh_density.png")
    print(f"linear theory: {sigma:.4f}; wrote {out / 'kh_amplitude.png'}, kh_density.png")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--nx", type=int, nargs="+", default=[64, 128, 256],
                    help="points per row (N = n_x * rows, rows ~ 1.15 n_x)")
    ap.add_argument("--estimators", nargs="+", default=["sph", "dtfe"])
    ap.add_argument("--t-end", type=float, default=2.0)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="scene override for every run, e.g. --set hydro.alpha=0.1")
    ap.add_argument("--out", default="experiments/output/kelvin_helmholtz")
    ap.add_argument("--combine", nargs="+", metavar="DIR", help="run nothing: plot the M(t) "
                    "curves of the kh.json files in these folders together into --out and "
                    "print their table")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.combine:
        return combine([Path(d) for d in a.combine], out)
    sigma = profile_rate(a.set)
    print(f"linear growth rate of the profile: {sigma:.4f}", flush=True)
    results, curves, fields = [], {}, {}
    for n_x in a.nx:
        for est in a.estimators:
            print(f"kelvin-helmholtz: {est}, n_x = {n_x} ...", flush=True)
            res, t, M, f = run(est, n_x, a.t_end, a.set,
                               partial=out / f"partial_{est}_{n_x}.json")
            np.savez_compressed(out / f"fields_{est}_{n_x}.npz",
                                **{f"pos_{t:g}": v[0] for t, v in f.items()},
                                **{f"rho_{t:g}": v[1] for t, v in f.items()})
            res["rate_linear_theory"] = sigma
            print(json.dumps({k: v for k, v in res.items() if k not in ("timing", "curve")}),
                  flush=True)
            results.append(res)
            curves[(est, n_x)], fields[(est, n_x)] = (t, M), f
            (out / "kh.json").write_text(json.dumps(results, indent=1))
    plot_amplitudes(results, sigma, out / "kh_amplitude.png",
                    "Kelvin-Helmholtz: growth of the seeded mode" +
                    (f" ({', '.join(a.set)})" if a.set else ""))
    plot_fields(fields, out / "kh_density.png")
    print(f"wrote {out}/kh.json, kh_amplitude.png, kh_density.png")


if __name__ == "__main__":
    main()
