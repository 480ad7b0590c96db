"""Ours against the seed's: the galaxy runs of experiments/galaxy_runs.py, after `hydro
analyse`, side by side with the numbers the seed gives (galaxy-model.md sections 5.3 and 8,
with the seed's lines).

    python experiments/galaxy_results.py [--root runs]

Reads RUN/analysis/analysis.json of each run folder present (a job not run yet is listed as
missing) and writes experiments/output/galaxy_results/: sfr.png (SFR(t) in 10 Myr bins, one
panel per chapter, the seed's values as bands and marks), table.md (the comparison table) and
numbers.json. SFR numbers in Msun/yr; "mean" and "range" are over the bins after the run's
transient (the job's, galaxy_runs.JOBS).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from galaxy_runs import JOBS

OUT = Path(__file__).parent / "output" / "galaxy_results"

# what the seed says, per run: text, and for the SFR panel a band (lo, hi) or a peak mark
SEED = {
    "dwarf-small-pp": ("SFR 0.003-0.03 in bursts, period ~165 Myr, HI sigma 3-10 km/s "
                       "[L1310-L1334]", (0.003, 0.03), None),
    "dwarf-small-nofb": ("smooth disk, gas motions 2-3 km/s [L1349]", None, None),
    "disk-A-small": ("peak SFR 0.6; steady after ~200 Myr [L617, L631]", None, 0.6),
    "disk-D-small": ("peak SFR 0.4 [L631]", None, 0.4),
    "disk-B-small": ("peak SFR 1.2, gas consumption ~1 Gyr [L631]", None, 1.2),
    "disk-C-small": ("SFR very low [L631]", None, None),
    "disk-D-pp-small": ("with SN: lower SFR than without [L635]", None, None),
    "bcd-a1-small": ("~0.015, excursions to 0.05 [L1613]", (0.015, 0.05), None),
    "bcd-a2-small": ("~0.002 [L1618]", (0.002, 0.002), None),
    "bcd-b2-small": ("~0.001, shot-noise variations [L1613]", (0.001, 0.001), None),
    "bcd-b1-small": ("mean ~ A1's, regular [L1618]", (0.015, 0.015), None),
    "dirr-kf": ("sigma > 10 km/s, voids < 1 kpc, N_HI threshold 1-2e20 [L1056, L1085, L1104]",
                None, None),
    "dirr-pp": ("sigma > 10 km/s, voids < 1 kpc, N_HI threshold 1-2e20 [L1056, L1085, L1104]",
                None, None),
    "dirr-sp": ("no sigma > 10 km/s, H-alpha only below 7 km/s [L1085, L1106]", None, None),
    "h2-mu3.5-z0.2-small": ("f_H2 0.001; SFR ~0.002 [L2028, L2041]", None, None),
    "h2-mu17.5-z0.2-small": ("f_H2 0.03 [L2028]", None, None),
    "h2-mu3.5-z1-small": ("f_H2 0.17; SFR ~0.003 [L2028, L2041]", None, None),
    "h2-mu17.5-z1-small": ("f_H2 0.4 [L2028]", None, None),
    "h2-cool-z1-small": ("f_H2 with H2 cooling: little change [L2070, L2074]", None, None),
    "h2-fsf2.5-z1-small": ("small f_sf quenches H2 (Fig. 6.8) [L2064-L2067]", None, None),
    "h2-fsf20-z1-small": ("f_sf dependence strong (Fig. 6.8) [L2064-L2067]", None, None),
    "h2-mu3.5-z1-half": ("resolution: more H2 at higher resolution, 2-5x at low Z [L2078]",
                         None, None),
    "h2-mu3.5-z1-double": ("resolution: more H2 at higher resolution, 2-5x at low Z [L2078]",
                           None, None),
    "h2-mu3.5-z1-full": ("f_H2 0.17; SFR ~0.003 [L2028, L2041]", None, None),
}
PANELS = {"ch. 4 dwarf": ("dwarf",), "ch. 2 disk": ("disk",), "ch. 5 BCD grid": ("bcd",),
          "ch. 3.5 dIrr feedback and ch. 6 H2 dwarf": ("dirr", "h2")}


def summarise(name: str, a: dict) -> dict:
    """The numbers of one run's analysis.json that the table compares."""
    transient = JOBS[name][3]
    sf = a.get("star_formation", {})
    b = sf.get("bins_10Myr")
    row = {"t_last": a.get("t_last"), "mass_formed": sf.get("mass_formed")}
    if b:
        e, s = np.asarray(b["edges"], float), np.asarray(b["sfr"], float)
        tc = 0.5 * (e[1:] + e[:-1])
        late = tc > transient
        row.update(t=tc.tolist(), sfr=s.tolist(), peak=float(s.max()),
                   t_peak=float(tc[np.argmax(s)]))
        if late.any():
            row.update(mean=float(s[late].mean()),
                       p10_p90=np.percentile(s[late], [10, 90]).tolist())
    row["R90"] = sf.get("sf_density", {}).get("R90")
    last = list(a.get("per_snapshot", {}).values())[-1] if a.get("per_snapshot") else {}
    hi = last.get("HI", {})
    row["sigma_HI_10_50_90"] = hi.get("sigma_percentiles_10_50_90")
    row["power_slope"] = hi.get("power", {}).get("slope")
    row["phases"] = last.get("phases", {}).get("fractions")
    ha = last.get("halpha", {})
    row["N_HI_halpha_5_50"] = ha.get("N_HI_of_bright_pixels_5_50")
    rot = last.get("rotation", {})
    row["bulk_sigma_3d"] = (rot.get("gas_bulk_dispersion", {}).get("sigma_3d"),
                            rot.get("gas_bulk_dispersion_below_5000K", {}).get("sigma_3d"))
    h2 = a.get("h2_time")
    row["f_H2"] = h2["f_H2"][-1] if h2 else None
    if h2:
        t, f = np.array(h2["time"]), np.array(h2["f_H2"])
        row["f_H2_time"] = {"time": t.tolist(), "f_H2": f.tolist()}
        row["f_H2_50_100"] = [float(f[np.argmin(np.abs(t - T))]) for T in (50.0, 100.0)] \
            if t.max() >= 100.0 else None
        row["f_H2_max"] = (float(f.max()), float(t[np.argmax(f)]))
        bd = last.get("H2", {}).get("by_density")
        if bd:
            row["h2_by_density"] = bd
        row["n_H_99"] = last.get("phases", {}).get("n_H_99")
        n = [int(v.split("=")[1]) for v in JOBS[name][1] if v.startswith("ic.n=")]
        row["m_gas"] = 1e8 / (n[0] if n else 200000)      # dwarf-h2: 1e8 Msun of gas
    drift = a.get("budget", {}).get("drift_rel")
    row["drift_rel_max"] = float(np.nanmax(np.abs(drift))) if drift else None
    return row


def fmt(x, f="{:.3g}"):
    if x is None:
        return "-"
    if isinstance(x, (list, tuple)):
        return " / ".join(fmt(v, f) for v in x)
    return f.format(x)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--root", default="runs", help="folder of the run folders (default runs)")
    a = p.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    rows, missing = {}, []
    for name in JOBS:
        f = Path(a.root) / name / "analysis" / "analysis.json"
        if f.exists():
            rows[name] = summarise(name, json.loads(f.read_text()))
        else:
            missing.append(name)
    lines = ["| run | t [Myr] | SFR peak (at Myr) | SFR mean, 10-90 % after transient | "
             "R90 SF [kpc] | HI sigma 10/50/90 [km/s] | gas bulk sigma 3-D, all / < 5000 K "
             "[km/s] | mass < 300 K / warm | "
             "N_HI of H-alpha pixels 5/50 % | f_H2 | drift | seed |", "|" + "---|" * 12]
    for name, r in rows.items():
        ph = r["phases"] or {}
        cold = ph.get("cold")
        warm = ph.get("warm")
        lines.append(
            f"| {name} | {fmt(r['t_last'], '{:.0f}')} | {fmt(r.get('peak'))} "
            f"({fmt(r.get('t_peak'), '{:.0f}')}) | {fmt(r.get('mean'))}, "
            f"{fmt(r.get('p10_p90'))} | {fmt(r['R90'], '{:.2f}')} | "
            f"{fmt(r['sigma_HI_10_50_90'], '{:.1f}')} | "
            f"{fmt(r['bulk_sigma_3d'][0], '{:.1f}')} / "
            f"{fmt(r['bulk_sigma_3d'][1], '{:.1f}')} | {fmt(cold, '{:.2f}')} / "
            f"{fmt(warm, '{:.2f}')} | {fmt(r['N_HI_halpha_5_50'], '{:.1e}')} | "
            f"{fmt(r['f_H2'], '{:.2g}')} | "
            f"{fmt(r['drift_rel_max'], '{:.1e}')} | {SEED[name][0]} |")
    h2rows = [(n, r) for n, r in rows.items() if n.startswith("h2-")]
    if h2rows:
        lines += ["", "| H2 run | m_gas [Msun] | f_H2 at 50 / 100 Myr | max f_H2 (at Myr) | "
                  "n_H 99 % [cm^-3] | H mass at n_H 1-10 / > 10 cm^-3 | f_H2 there | seed |",
                  "|" + "---|" * 8]
        for name, r in h2rows:
            bd = r.get("h2_by_density")
            share = f = None
            if bd:
                share = [bd["mass_share"][2], sum(v or 0.0 for v in bd["mass_share"][3:])]
                f = bd["f_H2"][2:4]
            fm = r.get("f_H2_max") or (None, None)
            lines.append(f"| {name} | {fmt(r.get('m_gas'), '{:.0f}')} | "
                         f"{fmt(r.get('f_H2_50_100'), '{:.2g}')} | {fmt(fm[0], '{:.2g}')} "
                         f"({fmt(fm[1], '{:.0f}')}) | {fmt(r.get('n_H_99'), '{:.1f}')} | "
                         f"{fmt(share, '{:.3f}')} | {fmt(f, '{:.2g}')} | {SEED[name][0]} |")
    if missing:
        lines.append(f"\nNot run (no analysis.json): {', '.join(missing)}")
    (OUT / "table.md").write_text("\n".join(lines) + "\n")
    (OUT / "numbers.json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    for ax, (title, prefixes) in zip(axes.flat, PANELS.items()):
        for name, r in rows.items():
            if not name.startswith(prefixes) or "t" not in r:
                continue
            line, = ax.step(r["t"], r["sfr"], where="mid", label=name)
            band, peak = SEED[name][1], SEED[name][2]
            if band is not None:
                ax.axhspan(band[0] * 0.9, band[1] * 1.1, color=line.get_color(), alpha=0.15)
            if peak is not None:
                ax.axhline(peak, color=line.get_color(), ls=":", lw=1)
        ax.set_yscale("log")
        ax.set_xlabel("t [Myr]")
        ax.set_ylabel("SFR [Msun/yr] (10 Myr bins)")
        ax.set_title(f"{title} (bands, dotted: the seed's)", fontsize=10)
        if ax.lines:
            ax.legend(fontsize=7)
    fig.suptitle("Star formation of the galaxy runs against the seed's values")
    fig.tight_layout()
    fig.savefig(OUT / "sfr.png", dpi=110)


if __name__ == "__main__":
    main()
