"""Reproduce the seed's ISM equilibrium figures (Pelupessy 2005, Figs. 2.2, 2.3, 2.6-2.10).

Everything is computed with hydro.ism, the same rate functions the dynamics calls. Output
(PNG + one JSON) goes to experiments/output/equilibrium/ (created here):

  fig2_2_ionization.png      x_e(T) for zeta/n_H = 1.8e-2 .. 1.8e3 (x 1e-17 cm^3 s^-1)
  fig2_3_cooling.png         Lambda*(T) for Z = Zsun and 0.2 Zsun at those zeta/n, and the
                             per-element contributions at zeta/n = 18e-17, Z = Zsun
  fig2_6_models.png          models A-D, Z = Zsun, G0 = 10
  fig2_7_G0.png              model D, G0 = 1, 10, 100
  fig2_8_cosmic_rays.png     model D, zeta = 1, 5, 40 x 1.8e-17 s^-1, G0 = 10
  fig2_9_composition.png     model D, abundance sets, G0 = 1
  fig2_10_low_Z.png          model D, Z = Zsun/5, G0 = 1, 10, 100
  analytic_models.png        model D vs Koyama-Inutsuka and Dalgarno-McCray fits, G0 = 1.7
  equilibrium_numbers.json   P_min/P_max for model D (G0 = 1.7) and KI02, DM-fit scan and
                             the two-phase-box recommendation

Run:  python experiments/equilibrium_curves.py      (about a minute on 2 cores)
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hydro.ism import ELEMENTS, ThermalModel, equilibrium_curve, implicit_step  # noqa: E402
from hydro.ism.abundances import abundances  # noqa: E402
from hydro.ism.ionization import electron_fraction  # noqa: E402
from hydro.ism.plot import plot_equilibrium  # noqa: E402
from hydro.ism.tables import element_cooling  # noqa: E402
from hydro.units import MYR  # noqa: E402

OUT = Path(__file__).resolve().parent / "output" / "equilibrium"
ZETA = 1.8e-17
Q_UNIT = 1e-17            # zeta/n in the seed's Figs. 2.2/2.3 is in units of 1e-17 cm^3 s^-1
Q_LABELS = [1.8e-2, 1.8e-1, 1.8, 18.0, 180.0, 1.8e3]

checks: list[tuple[str, bool, str]] = []


def check(name, ok, detail=""):
    checks.append((name, bool(ok), detail))


def branch_checks(tag, c, solved_xe=True):
    """The behaviour every equilibrium figure must show (seed ch. 2.4 / Fig. 4.1).

    "Low n" is n_H <= 3e-3 and "high n" the top of the curve, n_H = 1e3 cm^-3. Where
    the warm gas is collisionally or strongly CR-ionized (constant-eps models A and C at
    G0 = 10 reach 1.6-2.8e4 K at n < 3e-3; zeta x 40) the x_e ~ 0.1 check is reported
    as a "note", not a failure: that is the physics, not a bug.
    """
    lo, hi = c.n <= 3e-3, c.n >= c.n[-1]
    check(f"{tag}: warm branch T ~ 1e4 K at low n", np.all((c.T[lo] > 5e3) & (c.T[lo] < 3e4)),
          f"T(n<=3e-3) = {c.T[lo].min():.3g}..{c.T[lo].max():.3g} K")
    xe_ok = np.all((c.x_e[lo] > 0.03) & (c.x_e[lo] < 0.5))
    hot = np.any(c.T[lo] > 1.3e4) or np.any(c.x_e[lo] > 0.5)
    check(f"{tag}: x_e ~ 0.1 at low n", xe_ok or hot,
          f"x_e = {c.x_e[lo].min():.3g}..{c.x_e[lo].max():.3g}"
          + ("" if xe_ok else " (note: hot/strongly ionized warm gas)"))
    check(f"{tag}: cold branch T < 100 K at high n", np.all(c.T[hi] < 100),
          f"T(n=1e3) = {c.T[hi].max():.3g} K")
    if solved_xe:
        check(f"{tag}: x_e < 1e-3 at high n", np.all(c.x_e[hi] < 1e-3),
              f"x_e = {c.x_e[hi].max():.3g}")
    check(f"{tag}: unstable range dP/dn < 0", c.has_unstable_range,
          "" if not c.has_unstable_range else
          f"P/k {c.P_min_over_k:.3g}..{c.P_max_over_k:.3g} K cm^-3")


def unstable_numbers(c):
    if not c.has_unstable_range:
        return None
    return {"P_min_over_k": c.P_min_over_k, "n_at_P_min": c.n_at_P_min,
            "P_max_over_k": c.P_max_over_k, "n_at_P_max": c.n_at_P_max,
            "T_at_P_min": c.P_min_over_k / c.n_at_P_min,
            "T_at_P_max": c.P_max_over_k / c.n_at_P_max}


def fig_2_2():
    import matplotlib.pyplot as plt
    T = np.logspace(1, 6, 400)
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for q in Q_LABELS:
        x = electron_fraction(T, ZETA / (q * Q_UNIT), zeta_cr=ZETA)
        ax.loglog(T, x, label=fr"$\zeta/n$ = {q:g}")
    xlo = electron_fraction(T, ZETA / (Q_LABELS[0] * Q_UNIT), zeta_cr=ZETA)
    xhi = electron_fraction(T, ZETA / (Q_LABELS[-1] * Q_UNIT), zeta_cr=ZETA)
    check("Fig 2.2: x_e rises with zeta/n at 100 K", xhi[np.searchsorted(T, 100)] >
          10 * xlo[np.searchsorted(T, 100)])
    check("Fig 2.2: CIE at 1e6 K gives x_e ~ 1.17", abs(xlo[-1] - 1.17) < 0.02, f"{xlo[-1]:.4f}")
    ax.set_xlabel("T [K]")
    ax.set_ylabel(r"$x_e = n_e/n_{\rm H}$")
    ax.set_title(r"Fig. 2.2: ionization, $\zeta/n$ in $10^{-17}$ cm$^3$ s$^{-1}$", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "fig2_2_ionization.png", dpi=110)
    plt.close(fig)


def fig_2_3():
    import matplotlib.pyplot as plt
    T = np.logspace(1, 8.9, 500)
    fig, axes = plt.subplots(3, 1, figsize=(5.5, 11))
    for ax, Z, title in ((axes[0], 1.0, "Z = Zsun"), (axes[1], 0.2, "Z = 0.2 Zsun")):
        for q in Q_LABELS:
            n = ZETA / (q * Q_UNIT)
            m = ThermalModel("D", Z=Z, zeta_cr=ZETA)
            lam = m.rates(np.full_like(T, n), T).Lambda / n**2
            ax.loglog(T, lam, label=fr"$\zeta/n$ = {q:g}")
        ax.set_ylim(1e-28, 1e-20)
        ax.set_ylabel(r"$\Lambda^*$ [erg cm$^3$ s$^{-1}$]")
        ax.set_title(f"Fig. 2.3: cooling curves, {title}", fontsize=9)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    n18 = ZETA / (18 * Q_UNIT)
    x = electron_fraction(T, n18, zeta_cr=ZETA)
    a = abundances("solar")
    ax = axes[2]
    contrib = {}
    for i, el in enumerate(ELEMENTS):
        c = a[i] * (x * element_cooling(T, el, "e") + element_cooling(T, el, "H"))
        contrib[el] = c
        if c.max() > 0:
            ax.loglog(T, np.where(c > 0, c, np.nan), label=el)
    tot = ThermalModel("D").rates(np.full_like(T, n18), T).Lambda / n18**2
    ax.loglog(T, tot, "k--", lw=1, label="total")
    ax.set_ylim(1e-28, 1e-20)
    ax.set_xlabel("T [K]")
    ax.set_ylabel(r"$A_X(x_e L^e_X + L^H_X)$ [erg cm$^3$ s$^{-1}$]")
    ax.set_title(r"contributions, $\zeta/n$ = 18, Z = Zsun", fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT / "fig2_3_cooling.png", dpi=110)
    plt.close(fig)
    sel = (T > 30) & (T < 1000)
    check("Fig 2.3: C dominates below 1000 K",
          np.all(contrib["C"][sel] >= np.max([contrib[e][sel] for e in ELEMENTS if e != "C"], 0)))
    sel = (T > 3000) & (T < 9000)
    check("Fig 2.3: Fe dominates 3000-9000 K",
          np.all(contrib["Fe"][sel] >= np.max([contrib[e][sel] for e in ELEMENTS if e != "Fe"],
                                              0)))
    check("Fig 2.3: total equals sum of elements (eq. 2.14)",
          np.allclose(sum(contrib.values()), tot, rtol=1e-10))


def curves_fig(name, models, labels, title, solved=None):
    curves = [equilibrium_curve(m) for m in models]
    plot_equilibrium(curves, labels, OUT / name, title=title)
    for c, lab, s in zip(curves, labels, solved or [True] * len(curves)):
        branch_checks(f"{name} [{lab}]", c, solved_xe=s)
    return curves


def two_phase_box():
    """DM fit + photoelectric heating (G0 = 1.7): which (x_e, eps) make n = 0.3 unstable."""
    rows = []
    n0, T0 = 0.3, 1e4
    for xe in (0.01, 0.02, 0.03, 0.05, 0.1, 0.2):
        for eps in (0.01, 0.02, 0.03, 0.05, 0.07, 0.1):
            m = ThermalModel("dalgarno-mccray", G0=1.7, x_e=xe, eps=eps)
            c = equilibrium_curve(m, num=121)
            r = m.rates(n0, T0)
            row = {"x_e": xe, "eps": eps, **(unstable_numbers(c) or {}),
                   "net_at_start": float(r.net), "t_cool_at_start_Myr": float(r.t_cool / MYR),
                   "T_eq_at_n0": float(m.equilibrium_temperature(n0, T0))}
            if c.has_unstable_range:
                row["P0_in_unstable_pressure_range"] = bool(
                    c.P_min_over_k < n0 * T0 < c.P_max_over_k)
                row["n0_in_unstable_density_range"] = bool(c.n_at_P_max < n0 < c.n_at_P_min)
            row["cools_at_start"] = bool(r.net < 0)
            rows.append(row)
    return rows


def isobaric_field_unstable(m, n, T, h=0.01):
    """Field (1965) isobaric criterion d(net cooling per mass)/dT at fixed P < 0."""
    P = n * T
    Ts = T * np.array([1 - h, 1 + h])
    r = m.rates(P / Ts, Ts)
    L = -r.net / r.rho
    return bool(L[1] - L[0] < 0)


def isochoric_history(m, n0=0.3, T0=1e4, t_end=15 * MYR, nstep=3000):
    """T(t) of uniform gas at fixed n0 (implicit steps of t_end/nstep)."""
    T = np.array([T0])
    out = [T0]
    for _ in range(nstep):
        T = implicit_step(m, n0, t_end / nstep, T=T)
        out.append(float(T[0]))
    return np.linspace(0, t_end, nstep + 1), np.array(out)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    fig_2_2()
    fig_2_3()
    abcd = curves_fig("fig2_6_models.png", [ThermalModel(k, G0=10) for k in "ABCD"],
                      [f"model {k}" for k in "ABCD"], "Fig. 2.6: models A-D, Z = Zsun, G0 = 10",
                      solved=[False, False, True, True])
    widths = {k: np.log10(c.P_max_over_k / c.P_min_over_k) for k, c in zip("ABCD", abcd)}
    check("Fig 2.6: model D has the narrowest unstable pressure range",
          all(widths["D"] < widths[k] for k in "ABC"),
          ", ".join(f"{k}: {w:.2f} dex" for k, w in widths.items()))
    curves_fig("fig2_7_G0.png", [ThermalModel("D", G0=g) for g in (1, 10, 100)],
               ["G0 = 1", "G0 = 10", "G0 = 100"], "Fig. 2.7: model D, Z = Zsun")
    curves_fig("fig2_8_cosmic_rays.png",
               [ThermalModel("D", G0=10, zeta_cr=f * ZETA) for f in (1, 5, 40)],
               [fr"$\zeta$ = {f} x 1.8e-17" for f in (1, 5, 40)],
               "Fig. 2.8: model D, cosmic-ray rate, G0 = 10")
    comp = [("solar", 1.0), ("solar", 0.2), ("0.1-solar", 1.0), ("FeSi-depl", 1.0),
            ("C-depl", 1.0)]
    curves_fig("fig2_9_composition.png",
               [ThermalModel("D", G0=1, abundances=s, Z=z) for s, z in comp],
               [f"{s}" + (f", Z = {z}" if z != 1 else "") for s, z in comp],
               "Fig. 2.9: model D, composition, G0 = 1")
    curves_fig("fig2_10_low_Z.png",
               [ThermalModel("D", G0=g, abundances="0.2-solar") for g in (1, 10, 100)],
               ["G0 = 1", "G0 = 10", "G0 = 100"], "Fig. 2.10: model D, Z = Zsun/5")

    d17 = equilibrium_curve(ThermalModel("D", G0=1.7))
    d17_nocut = equilibrium_curve(ThermalModel("D", G0=1.7, pe_cutoff=False))
    ki = equilibrium_curve(ThermalModel("koyama-inutsuka"))
    dm = {xe: equilibrium_curve(ThermalModel("dalgarno-mccray", G0=1.7, x_e=xe, eps=0.05))
          for xe in (0.01, 0.1)}
    plot_equilibrium([d17, ki, dm[0.01], dm[0.1]],
                     ["model D", "Koyama-Inutsuka", "DM fit x_e = 0.01", "DM fit x_e = 0.1"],
                     OUT / "analytic_models.png",
                     title="G0 = 1.7, zeta = 1.8e-17: model D vs analytic cooling fits")
    ref = {"P_min_over_k": 1.60e3, "n_at_P_min": 8.7, "P_max_over_k": 5.01e3, "n_at_P_max": 0.99}
    kin = unstable_numbers(ki)
    check("KI02 P_min/P_max match ism-data.md section 9 (P/k = n_H T) to 1 %",
          all(abs(kin[k] / v - 1) < 0.01 for k, v in ref.items()),
          ", ".join(f"{k} = {kin[k]:.4g}" for k in ref))

    scan = two_phase_box()
    good = [r for r in scan if r.get("n0_in_unstable_density_range") and r["cools_at_start"]]
    best = max(good, key=lambda r: r["t_cool_at_start_Myr"]) if good else None
    candidates = {}
    for xe, eps in ((0.1, 0.05), (0.05, 0.03), (0.05, 0.05), (0.03, 0.05), (0.02, 0.01)):
        cm = ThermalModel("dalgarno-mccray", G0=1.7, x_e=xe, eps=eps)
        t, T = isochoric_history(cm)
        Teq0 = float(cm.equilibrium_temperature(0.3, 1e4))
        below = np.flatnonzero(T < 1e3)
        rr = cm.rates(0.3, Teq0)
        candidates[f"x_e={xe}, eps={eps}"] = {
            "T_after_Myr": {f"{tt / MYR:g}": float(np.interp(tt, t, T))
                            for tt in np.array([0.25, 0.5, 1, 2, 5, 15]) * MYR},
            "t_below_1000K_Myr": float(t[below[0]] / MYR) if below.size else None,
            "T_eq_at_n0": Teq0,
            "thermal_time_at_T_eq_Myr": float(rr.rho * rr.u / rr.Lambda / MYR),
            "isobaric_unstable_at_start": isobaric_field_unstable(cm, 0.3, 1e4),
            "isobaric_unstable_at_T_eq": isobaric_field_unstable(cm, 0.3, Teq0)}
    box = {}
    for xe in (0.01, 0.1):
        m = ThermalModel("dalgarno-mccray", G0=1.7, x_e=xe, eps=0.05)
        r = m.rates(0.3, 1e4)
        box[f"x_e={xe}"] = {**(unstable_numbers(dm[xe]) or {}),
                            "t_cool_Myr_at_n0.3_T1e4": float(r.t_cool / MYR),
                            "net_at_n0.3_T1e4": float(r.net),
                            "T_eq_at_n0.3": float(m.equilibrium_temperature(0.3, 1e4))}
    result = {
        "convention": "P/k = n_H T [K cm^-3]; n = n_H [cm^-3]; t_cool = rho u / |Gamma - Lambda|",
        "model_D_G0_1.7": {**unstable_numbers(d17), "parameters": ThermalModel("D").describe()},
        "model_D_G0_1.7_without_pe_cutoff": unstable_numbers(d17_nocut),
        "koyama_inutsuka": kin,
        "koyama_inutsuka_reference_ism_data_9": ref,
        "dalgarno_mccray_G0_1.7_eps_0.05": box,
        "two_phase_box_scan": scan,
        "two_phase_box_longest_tcool_with_n0_unstable": best,
        "two_phase_box_isochoric_candidates": candidates,
        "checks": [{"check": n, "ok": ok, "detail": d} for n, ok, d in checks],
    }
    with open(OUT / "equilibrium_numbers.json", "w") as fh:
        json.dump(result, fh, indent=1)

    print(f"figures and JSON in {OUT}")
    for n, ok, d in checks:
        print(f"  [{'ok' if ok else 'FAIL'}] {n}  {d}")
    for tag, v in (("model D, G0=1.7", unstable_numbers(d17)), ("KI02", kin)):
        print(f"{tag}: P_min/k = {v['P_min_over_k']:.4g} at n = {v['n_at_P_min']:.3g}, "
              f"P_max/k = {v['P_max_over_k']:.4g} at n = {v['n_at_P_max']:.3g}")
    for k, v in box.items():
        print(f"DM fit {k}, eps=0.05: P/k {v.get('P_min_over_k', float('nan')):.4g}.."
              f"{v.get('P_max_over_k', float('nan')):.4g} (n {v.get('n_at_P_max', 0):.3g}.."
              f"{v.get('n_at_P_min', 0):.3g}), t_cool(0.3, 1e4 K) = "
              f"{v['t_cool_Myr_at_n0.3_T1e4']:.3g} Myr, T_eq(0.3) = {v['T_eq_at_n0.3']:.4g} K")
    if best:
        print(f"longest t_cool with n0 = 0.3 in the unstable density range: x_e = {best['x_e']}, "
              f"eps = {best['eps']}, t_cool = {best['t_cool_at_start_Myr']:.3g} Myr")
    for k, v in candidates.items():
        print(f"isochoric n = 0.3 from 1e4 K, {k}: T(1, 5, 15 Myr) = "
              f"{v['T_after_Myr']['1']:.0f}, {v['T_after_Myr']['5']:.0f}, "
              f"{v['T_after_Myr']['15']:.0f} K; T_eq = {v['T_eq_at_n0']:.0f} K, "
              f"isobarically unstable at start/T_eq: {v['isobaric_unstable_at_start']}/"
              f"{v['isobaric_unstable_at_T_eq']}, thermal time at T_eq "
              f"{v['thermal_time_at_T_eq_Myr']:.2g} Myr")
    return 0 if all(ok for _, ok, _ in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
