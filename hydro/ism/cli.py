"""Command line: ``hydro equilibrium`` — thermal-equilibrium curve of an ISM model.

``add_equilibrium_parser(subparsers)`` adds the subcommand to an argparse subparsers object
(the ``hydro`` console script wires it in); ``run_equilibrium(args)`` runs it and returns
the exit status. Meanwhile it also runs as ``python -m hydro.ism.cli equilibrium ...``.
"""
from __future__ import annotations

import argparse
import json
import sys

DESCRIPTION = """\
Thermal-equilibrium curve (heating = cooling) of the neutral-ISM model of Pelupessy (2005,
ch. 2.4) over hydrogen densities n_H = 1e-3 .. 1e3 cm^-3, and the thermally unstable
pressure range (dP/dn < 0) if there is one.

Units: n = n_H [cm^-3] (hydrogen nuclei); T [K]; P_over_k = n_H T [K cm^-3] (hydrogen
nuclei only; the total gas pressure is (1 + 0.085 + x_e) times larger, key P_tot_over_k);
x_e = n_e/n_H; Lambda = cooling (= heating) rate [erg cm^-3 s^-1]; Lambda_per_H =
Lambda/n_H [erg s^-1]. Inputs: --g0 in Habing units (1.6e-3 erg cm^-2 s^-1); --zeta in
s^-1; --z dimensionless, the metallicity in units of the abundance set (for the default
'solar' set this is Z/Zsun).

Models: A = constant photoelectric efficiency 0.05, x_e = 0.1; B = grain-charging
efficiency (eq. 2.16), x_e = 0.1; C = constant efficiency, x_e solved; D = full model;
dalgarno-mccray = Dalgarno & McCray (1972)-type neutral-gas cooling at fixed x_e (--xe,
default 0.1) with photoelectric heating (--eps, default 0.05); koyama-inutsuka = Koyama &
Inutsuka (2002) cooling and heating (corrected constants).
"""


def add_equilibrium_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``equilibrium`` subcommand to ``subparsers`` (from add_subparsers())."""
    from .abundances import ABUNDANCE_SETS
    from .model import MODELS, ZETA_CR_DEFAULT

    p = subparsers.add_parser(
        "equilibrium", help="thermal-equilibrium curve of an ISM model (n, T, P/k, x_e)",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", default="D", choices=MODELS,
                   help="thermal model (default: D, the seed's full model)")
    p.add_argument("--g0", type=float, default=1.7, metavar="G0",
                   help="FUV field in Habing units, 1.6e-3 erg cm^-2 s^-1 (default 1.7)")
    p.add_argument("--zeta", type=float, default=ZETA_CR_DEFAULT, metavar="ZETA",
                   help="primary cosmic-ray ionization rate [s^-1] (default 1.8e-17)")
    p.add_argument("--z", type=float, default=1.0, metavar="Z",
                   help="metallicity in units of the abundance set; Z/Zsun for 'solar' "
                        "(default 1); scales metals, not He, and the dust heating")
    p.add_argument("--abundances", default="solar", choices=list(ABUNDANCE_SETS),
                   help="abundance set (default solar = Grevesse & Sauval 1998)")
    p.add_argument("--xe", type=float, default=None, metavar="XE",
                   help="fixed x_e = n_e/n_H for A, B, dalgarno-mccray (default 0.1)")
    p.add_argument("--eps", default=None, metavar="EPS",
                   help="photoelectric efficiency for dalgarno-mccray: a number "
                        "(default 0.05) or 'full' for eq. 2.16")
    p.add_argument("--no-pe-cutoff", action="store_true",
                   help="drop Fi's exp(-(T/2e4)^2) high-T cutoff of the photoelectric "
                        "efficiency (eq. 2.16 literally)")
    p.add_argument("--n-min", type=float, default=1e-3, help="lowest n_H [cm^-3] (1e-3)")
    p.add_argument("--n-max", type=float, default=1e3, help="highest n_H [cm^-3] (1e3)")
    p.add_argument("--num", type=int, default=121, help="number of densities, log-spaced (121)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (arrays n, T, P_over_k, x_e, ...; "
                        "P_min_over_k, n_at_P_min, P_max_over_k, n_at_P_max if unstable)")
    p.add_argument("--plot", metavar="FILE", default=None,
                   help="also write a 4-panel plot (P/k, T, Lambda/n_H, x_e vs n) to FILE")
    p.set_defaults(func=run_equilibrium)
    return p


def _model_from_args(args):
    from .model import ThermalModel
    eps = args.eps
    if eps is not None and eps != "full":
        try:
            eps = float(eps)
        except ValueError:
            raise ValueError(f"--eps {args.eps!r}: give a number or 'full'") from None
    return ThermalModel(model=args.model, abundances=args.abundances, Z=args.z, G0=args.g0,
                        zeta_cr=args.zeta, x_e=args.xe, eps=eps,
                        pe_cutoff=not args.no_pe_cutoff)


def _table(curve, model) -> str:
    lines = [f"# thermal equilibrium, {model!r}",
             f"# {'n_H [cm^-3]':>12} {'T [K]':>11} {'P/k [K cm^-3]':>14} {'x_e':>10} "
             f"{'Lambda [erg cm^-3 s^-1]':>24}"]
    for n, T, P, x, L in zip(curve.n, curve.T, curve.P_over_k, curve.x_e, curve.Lambda):
        lines.append(f"  {n:12.4e} {T:11.4e} {P:14.4e} {x:10.3e} {L:24.4e}")
    if curve.has_unstable_range:
        lines.append(f"# unstable (dP/dn < 0): P_max/k = {curve.P_max_over_k:.4g} K cm^-3 at "
                     f"n_H = {curve.n_at_P_max:.4g}; P_min/k = {curve.P_min_over_k:.4g} K cm^-3 "
                     f"at n_H = {curve.n_at_P_min:.4g} cm^-3")
    else:
        lines.append("# no thermally unstable range (dP/dn >= 0 everywhere)")
    if curve.multivalued:
        lines.append("# note: several stable equilibria at some n; the curve follows the "
                     "branch from low n")
    return "\n".join(lines)


def run_equilibrium(args) -> int:
    """Run the ``equilibrium`` subcommand; returns 0 on success, 2 on bad input."""
    from .equilibrium import equilibrium_curve
    try:
        model = _model_from_args(args)
        curve = equilibrium_curve(model, n_min=args.n_min, n_max=args.n_max, num=args.num)
    except ValueError as exc:
        print(f"hydro equilibrium: error: {exc}", file=sys.stderr)
        return 2
    if args.plot:
        from .plot import plot_equilibrium
        label = f"{args.model}, G0={args.g0:g}, zeta={args.zeta:g}, Z={args.z:g}"
        plot_equilibrium([curve], [label], args.plot, title=f"thermal equilibrium: {label}")
    if args.json:
        out = curve.to_dict()
        out["parameters"] = model.describe()
        out["units"] = {"n": "cm^-3 (n_H)", "T": "K", "P_over_k": "K cm^-3 (n_H T)",
                        "P_tot_over_k": "K cm^-3 (n_tot T)", "x_e": "n_e/n_H",
                        "Lambda": "erg cm^-3 s^-1", "Lambda_per_H": "erg s^-1"}
        print(json.dumps(out))
    else:
        print(_table(curve, model))
    return 0


def main(argv=None) -> int:
    """Stand-alone entry point: ``python -m hydro.ism.cli equilibrium ...``."""
    parser = argparse.ArgumentParser(prog="hydro", description="hydro ISM tools")
    sub = parser.add_subparsers(dest="command", required=True)
    add_equilibrium_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
