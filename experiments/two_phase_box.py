"""The periodic two-phase ISM box (seed ch. 7.3) with SPH and with DTFE densities.

Runs the shipped ``two-phase-box`` scene (0.6 kpc periodic box, N = 64000 glass particles,
n_H = 0.3 cm^-3, T = 1e4 K, Dalgarno-McCray cooling at x_e = 0.1, photoelectric heating with
eps = 0.05 in 1.7 G0, no gravity; snapshots every Myr to 20 Myr) once per estimator, through
the same Runner as ``hydro run`` (so an interrupted run resumes from its last snapshot), then
analyses the snapshots:

- fractions.png   mass fractions of cold (T < 300 K), thermally unstable (300-5000 K) and
                  warm (T > 5000 K) gas against time, both estimators;
- phase_nT.png    mass-weighted n_H-T diagrams at 5, 10, 15, 20 Myr with the model's
                  thermal-equilibrium curve (hydro.ism.equilibrium_curve: the same cooling
                  function the dynamics integrates);
- slices.png      density in the zero-thickness mid-plane z = L/2 at 15 and 20 Myr, each run
                  with its own interpolant (SPH kernel sum; DTFE linear in the Delaunay
                  cells, eq. 7.5);
- pdf.png         mass-weighted PDF of log10 n_H at 5, 10, 15, 20 Myr;
- field_length.png  the Field length lambda_F = [kappa T / max(n^2 Lambda, n Gamma)]^(1/2)
                  (Begelman & McKee 1990; kappa = 2.5e3 T^(1/2) erg s^-1 cm^-1 K^-1, neutral
                  hydrogen, Parker 1953, as in Koyama & Inutsuka 2004) against the resolution
                  (h for SPH, W^(1/3) for DTFE) at 15 Myr: where lambda_F < h the thermal
                  instability is not resolved and the size of the cold clumps is set by the
                  particles, not by conduction (the runs have no conduction);
- summary.json    fractions per Myr, cold/warm median densities and contrast, Field-length
                  statistics, steps, wall time and its split per phase of the step;
- mesh/box_15Myr.vtu and mesh/run.xdmf (+ .h5)  the DTFE run's 15 Myr tessellation with
                  density, temperature and velocity, and the whole run as a time series,
                  for ParaView (hydro export-mesh does the same from the command line);
- density_comparison_15Myr/, _20Myr/  experiments/density_comparison.py on the SPH
                  snapshots at 15 and 20 Myr (the seed's Figs. 7.1 and 7.2 on our particles).

Units: n_H in cm^-3, T in K, lengths in pc in the plots, times in Myr.

    python experiments/two_phase_box.py                       # both runs (N = 64000) + analysis
    python experiments/two_phase_box.py --n 8000 --out /tmp/box8k
    python experiments/two_phase_box.py --analyse-only        # re-plot existing runs
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hydro import scene as S  # noqa: E402
from hydro import units as U  # noqa: E402
from hydro.run import Runner  # noqa: E402
from hydro.snapshot import Snapshot  # noqa: E402
from plotting import save_figure  # noqa: E402

T_COLD, T_WARM = 300.0, 5000.0
EPOCHS = (5.0, 10.0, 15.0, 20.0)   # Myr
KAPPA0 = 2.5e3                    # kappa = KAPPA0 T^(1/2) [erg s^-1 cm^-1 K^-1]
HERE = Path(__file__).resolve().parent


def run_box(estimator, n, out: Path) -> dict:
    """Run (or resume, or skip if finished) the scene with one estimator; wall time in s."""
    resolved = S.load("two-phase-box", [f"ic.n={n}", f"hydro.estimator='{estimator}'"])
    t_end = S.quantities(resolved)["run"]["t_end"]
    snaps = sorted(out.glob("snapshot_[0-9][0-9][0-9][0-9].hdf5"))
    wall_file = out / "wall.json"
    wall = json.loads(wall_file.read_text()) if wall_file.exists() else {"wall_s": 0.0}
    if snaps and Snapshot(snaps[-1]).time >= t_end * (1 - 1e-9):
        print(f"{estimator}: finished run found in {out}", flush=True)
        return wall
    runner = Runner(resolved, out=out, resume=bool(snaps))
    t0 = time.time()
    code = runner.run()
    wall["wall_s"] += time.time() - t0
    wall["steps"] = runner.sim.step_count
    wall["timing"] = {k: wall.get("timing", {}).get(k, 0.0) + v
                      for k, v in runner.sim.timing.items()}
    wall_file.write_text(json.dumps(wall, indent=1))
    if code:
        raise SystemExit(f"{estimator} run stopped (exit {code}); rerun to resume")
    return wall


def wall_from_log(out: Path) -> dict:
    """Wall time, steps and per-phase split from a run.log written by ``hydro run``."""
    import re
    log = (out / "run.log").read_text() if (out / "run.log").exists() else ""
    res = {}
    # one segment per start or --resume; each segment's wall clock restarts at 0
    total = 0.0
    for seg in re.split(r"resumed from .*\n", log):
        walls = re.findall(r"wall=(\d+)m(\d+)s", seg)
        if walls:
            total += int(walls[-1][0]) * 60 + int(walls[-1][1])
    res["wall_s"] = total
    res["segments"] = log.count("resumed from") + 1
    done = re.findall(r"done: .* in (\d+) steps; timing (\{.*\})", log)
    if done:
        res["steps"] = int(done[-1][0])
        res["timing"] = json.loads(done[-1][1])
    return res


def load_series(out: Path, model) -> list[dict]:
    """Per snapshot: t [Myr], n_H [cm^-3], T [K], mass [Msun], resolution [pc], pos [pc]..."""
    series = []
    for path in sorted(out.glob("snapshot_[0-9][0-9][0-9][0-9].hdf5")):
        s = Snapshot(path)
        rho_cgs = s.gas("Density") * U.CODE.density
        series.append({"t": s.time * U.CODE.time / U.MYR, "path": str(path),
                       "nH": model.hydrogen_density(rho_cgs), "T": s.gas("Temperature"),
                       "mass": s.gas("Masses"), "res_pc": s.gas("SmoothingLength") * 1e3,
                       "pos_pc": s.gas("Coordinates") * 1e3, "rho": s.gas("Density"),
                       "box_pc": s.box * 1e3, "state": s.state})
    if not series:
        raise SystemExit(f"no snapshots in {out}")
    return series


def at_epoch(series, t):
    k = int(np.argmin([abs(s["t"] - t) for s in series]))
    return series[k] if abs(series[k]["t"] - t) < 0.51 else None


def phase_fractions(s) -> dict:
    m = s["mass"] / s["mass"].sum()
    return {"cold": float(m[s["T"] < T_COLD].sum()),
            "unstable": float(m[(s["T"] >= T_COLD) & (s["T"] <= T_WARM)].sum()),
            "warm": float(m[s["T"] > T_WARM].sum())}


def field_length_pc(model, nH, T):
    """lambda_F = sqrt(kappa T / max(Lambda, Gamma)) [pc]; Lambda, Gamma per volume (cgs)."""
    r = model.rates(nH, np.clip(T, 10.0, None))
    kappa = KAPPA0 * np.sqrt(T)
    return np.sqrt(kappa * T / np.maximum(r.Lambda, r.Gamma)) / U.PC


def summarize(est, series, model, wall) -> dict:
    out = {"estimator": est, "n": int(len(series[0]["mass"])),
           "times_Myr": [s["t"] for s in series],
           "fractions": [phase_fractions(s) for s in series], **wall}
    last = series[-1]
    for t in EPOCHS:
        s = at_epoch(series, t)
        if s is None:
            continue
        cold, warm = s["T"] < T_COLD, s["T"] > T_WARM
        lf = field_length_pc(model, s["nH"], s["T"])
        ratio = lf / s["res_pc"]
        m = s["mass"] / s["mass"].sum()
        out[f"{t:g}Myr"] = {
            **phase_fractions(s),
            "n_cold_median": float(np.median(s["nH"][cold])) if cold.any() else None,
            "n_warm_median": float(np.median(s["nH"][warm])) if warm.any() else None,
            "n_max": float(s["nH"].max()), "n_min": float(s["nH"].min()),
            "T_cold_median": float(np.median(s["T"][cold])) if cold.any() else None,
            "contrast_max_min": float(s["nH"].max() / s["nH"].min()),
            "field_over_res_median": float(np.median(ratio)),
            "mass_unresolved_field": float(m[ratio < 1].sum()),
            "res_pc_median_cold": float(np.median(s["res_pc"][cold])) if cold.any() else None,
            "res_pc_median_warm": float(np.median(s["res_pc"][warm])) if warm.any() else None,
        }
    tim = last["state"].get("Timing", {})
    out["timing_last_segment_s"] = tim
    return out


# ---------------------------------------------------------------------- plots
def _save_line_plot(fig, ax, xlabel, ylabel, path):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=7, ncol=2)
    save_figure(fig, path)


def plot_fractions(runs, path):
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for est, ls in zip(runs, ("-", "--")):
        t = [s["t"] for s in runs[est]]
        fr = [phase_fractions(s) for s in runs[est]]
        for ph, c in (("cold", "C0"), ("unstable", "C2"), ("warm", "C3")):
            ax.plot(t, [f[ph] for f in fr], ls, color=c, label=f"{ph} ({est})")
    ax.set_title("cold T < 300 K, unstable 300-5000 K, warm T > 5000 K")
    _save_line_plot(fig, ax, "t [Myr]", "mass fraction", path)


def plot_phase(runs, model, path):
    from hydro.ism import equilibrium_curve
    curve = equilibrium_curve(model, n_min=1e-2, n_max=1e3)
    fig, axes = plt.subplots(len(runs), len(EPOCHS), figsize=(3.2 * len(EPOCHS), 3 * len(runs)),
                             sharex=True, sharey=True, squeeze=False)
    for r, est in enumerate(runs):
        for c, t in enumerate(EPOCHS):
            ax = axes[r, c]
            s = at_epoch(runs[est], t)
            if s is not None:
                ax.hist2d(np.log10(s["nH"]), np.log10(s["T"]), bins=80,
                          range=[[-2, 3], [1, 4.5]], weights=s["mass"], cmap="Greys",
                          norm=matplotlib.colors.LogNorm())
            ax.plot(np.log10(curve.n), np.log10(curve.T), "C3", lw=1, label="equilibrium")
            ax.set_title(f"{est}, {t:g} Myr", fontsize=9)
            if r == len(runs) - 1:
                ax.set_xlabel("log n_H [cm^-3]")
            if c == 0:
                ax.set_ylabel("log T [K]")
    axes[0, 0].legend(fontsize=7)
    save_figure(fig, path, dpi=110)


def _slice(est, s, res=300):
    import dtfe
    import sph
    pos, box = s["pos_pc"], s["box_pc"]
    m = s["mass"]
    if est == "sph":
        rho, h = sph.density(pos, m, n_neighbours=50, box=box)
        img, ext = sph.Interpolator(pos, m, rho, h, box=box).slice(rho, axis=2,
                                                                   resolution=(res, res))
    else:
        tess = dtfe.Tessellation(pos, box=box)
        img, ext = tess.slice(tess.density(m), axis=2, resolution=(res, res))
    # to n_H [cm^-3]: n_H is proportional to rho (fixed composition); rho here is Msun pc^-3,
    # the snapshot's Msun kpc^-3
    scale = float(np.median(s["nH"] / s["rho"])) * 1e9
    return img * scale, ext


def plot_slices(runs, path, epochs=(15.0, 20.0)):
    fig, axes = plt.subplots(len(runs), len(epochs), figsize=(4.6 * len(epochs), 4 * len(runs)),
                             squeeze=False)
    for r, est in enumerate(runs):
        for c, t in enumerate(epochs):
            ax = axes[r, c]
            s = at_epoch(runs[est], t)
            if s is None:
                ax.set_axis_off()
                continue
            img, ext = _slice(est, s)
            im = ax.imshow(np.log10(img.T), origin="lower", extent=ext, vmin=-1.5, vmax=2.5,
                           cmap="magma")
            ax.set_title(f"{est}, {t:g} Myr, z = L/2", fontsize=9)
            ax.set_xlabel("x [pc]")
            ax.set_ylabel("y [pc]")
            fig.colorbar(im, ax=ax, label="log n_H [cm^-3]")
    save_figure(fig, path, dpi=110)


def plot_pdf(runs, path):
    fig, ax = plt.subplots(figsize=(6.5, 4))
    bins = np.linspace(-2, 3.5, 56)
    for est, ls in zip(runs, ("-", "--")):
        for t, c in zip(EPOCHS, ("C0", "C1", "C2", "C3")):
            s = at_epoch(runs[est], t)
            if s is None:
                continue
            hist, _ = np.histogram(np.log10(s["nH"]), bins=bins, weights=s["mass"] / s["mass"].sum(),
                                   density=True)
            ax.step(bins[:-1], hist, ls, where="post", color=c, label=f"{est} {t:g} Myr")
    ax.set_yscale("log")
    _save_line_plot(fig, ax, "log n_H [cm^-3]", "mass-weighted PDF", path)


def plot_field_length(runs, model, path, t=15.0):
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 4), squeeze=False,
                             sharey=True)
    for k, est in enumerate(runs):
        ax = axes[0, k]
        s = at_epoch(runs[est], t)
        if s is None:
            continue
        lf = field_length_pc(model, s["nH"], s["T"])
        ax.hist2d(np.log10(s["nH"]), np.log10(lf / s["res_pc"]), bins=70, weights=s["mass"],
                  cmap="Greys", norm=matplotlib.colors.LogNorm())
        ax.axhline(0.0, color="C3", lw=1, label=r"$\lambda_F$ = resolution")
        ax.set_xlabel("log n_H [cm^-3]")
        ax.set_title(f"{est}, {t:g} Myr (resolution: {'h' if est == 'sph' else 'W^1/3'})",
                     fontsize=9)
        ax.legend(fontsize=7)
    axes[0, 0].set_ylabel(r"log $\lambda_F$ / resolution")
    save_figure(fig, path)


def export_mesh(series, out: Path):
    from dtfe import XdmfSeriesWriter, write_vtu
    from hydro.cli import snapshot_mesh
    out.mkdir(parents=True, exist_ok=True)
    s15 = at_epoch(series, 15.0)
    if s15 is not None:
        _, tess, point = snapshot_mesh(s15["path"])
        write_vtu(out / "box_15Myr.vtu", tess, point_data=point)
    with XdmfSeriesWriter(out / "run.xdmf") as w:
        for s in series:
            t, tess, point = snapshot_mesh(s["path"])
            w.add(t, tess, point_data=point)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=64000, help="gas particles (default 64000)")
    ap.add_argument("--estimators", nargs="+", default=["sph", "dtfe"], choices=["sph", "dtfe"])
    ap.add_argument("--out", default=str(HERE / "output" / "two_phase_box"))
    ap.add_argument("--analyse-only", action="store_true", help="do not run, only analyse")
    ap.add_argument("--no-mesh", action="store_true", help="skip the .vtu/.xdmf export")
    ap.add_argument("--no-comparison", action="store_true", help="skip density_comparison")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    model = S.thermal_model(S.quantities(S.load("two-phase-box", [f"ic.n={a.n}"])))

    walls, runs = {}, {}
    for est in a.estimators:
        d = out / est
        if not a.analyse_only:
            walls[est] = run_box(est, a.n, d)
        elif (d / "wall.json").exists():
            walls[est] = json.loads((d / "wall.json").read_text())
        else:
            walls[est] = wall_from_log(d)   # a run made with `hydro run`
        runs[est] = load_series(d, model)

    summary = {est: summarize(est, runs[est], model, walls[est]) for est in runs}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    plot_fractions(runs, out / "fractions.png")
    plot_phase(runs, model, out / "phase_nT.png")
    plot_pdf(runs, out / "pdf.png")
    plot_field_length(runs, model, out / "field_length.png")
    plot_slices(runs, out / "slices.png")
    for est in runs:
        print(json.dumps({k: v for k, v in summary[est].items()
                          if k not in ("fractions", "times_Myr")}, indent=1), flush=True)
    if not a.no_mesh and "dtfe" in runs:
        export_mesh(runs["dtfe"], out / "mesh")
    if not a.no_comparison and "sph" in runs:
        for t in (15.0, 20.0):   # the seed's epoch, and the evolved box
            s = at_epoch(runs["sph"], t)
            if s is not None:
                subprocess.run([sys.executable, str(HERE / "density_comparison.py"), "--snapshot",
                                s["path"], "--out", str(out / f"density_comparison_{t:g}Myr")],
                               check=True)


if __name__ == "__main__":
    main()
