"""Plots of thermal-equilibrium curves in the layout of the seed's Figs. 2.6-2.10.

Four panels against n_H: P/k = n_H T, T, the cooling (= heating) rate per H Lambda/n_H, and
x_e. matplotlib is imported only when a plot is made (Agg backend, files only).
"""
from __future__ import annotations

from pathlib import Path


def plot_equilibrium(curves, labels, path, title=None, panels=("P", "T", "L", "x")):
    """Write a figure of equilibrium ``curves`` (``EquilibriumCurve``) to ``path`` (PNG/PDF)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = {
        "P": ("P_over_k", r"$P/k = n_{\rm H}T$ [K cm$^{-3}$]"),
        "T": ("T", "T [K]"),
        "L": ("Lambda_per_H", r"$\Lambda/n_{\rm H}$ [erg s$^{-1}$ H$^{-1}$]"),
        "x": ("x_e", r"$x_e = n_e/n_{\rm H}$"),
    }
    ncol = 2 if len(panels) > 1 else 1
    nrow = (len(panels) + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 4.0 * nrow), squeeze=False)
    for ax, key in zip(axes.flat, panels):
        attr, ylabel = spec[key]
        for i, (c, lab) in enumerate(zip(curves, labels)):
            line, = ax.loglog(c.n, getattr(c, attr), label=lab,
                              ls=("-", "--", "-.", ":")[i % 4])
            if key == "P" and c.has_unstable_range:
                ax.plot([c.n_at_P_max, c.n_at_P_min], [c.P_max_over_k, c.P_min_over_k], "o",
                        color=line.get_color(), ms=4)
        ax.set_xlabel(r"$n_{\rm H}$ [cm$^{-3}$]")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="major", alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


__all__ = ["plot_equilibrium"]
