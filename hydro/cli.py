"""The ``hydro`` command line.

    hydro run SCENE [--set section.key=value ...] [--out DIR] [--resume]
    hydro scenes
    hydro equilibrium --model D --g0 1.7 [--json]
    hydro export-mesh SNAPSHOT OUT.vtu

``hydro <command> --help`` explains each command and its units.
"""
from __future__ import annotations

import argparse
import sys


def _export_mesh(args) -> int:
    from dtfe import Tessellation, write_vtu
    from .snapshot import Snapshot
    snap = Snapshot(args.snapshot)
    p = snap.particles()
    gas = p.gas
    tess = Tessellation(p.pos[gas], box=snap.box, backend=args.backend)
    rho = tess.density(p.mass[gas])
    point = {"density_dtfe": rho, "velocity": p.vel[gas], "mass": p.mass[gas]}
    for name in ("Density", "InternalEnergy", "Temperature", "SmoothingLength"):
        try:
            point[name] = snap.gas(name)
        except KeyError:
            pass
    out = write_vtu(args.out, tess, point_data=point)
    kept = int(len(tess.simplices))
    print(f"wrote {out}: {tess.n} particles, {kept} simplices"
          f"{' (periodic, ghosts ' + str(tess.stats.get('ghosts')) + ')' if tess.box is not None else ''}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hydro", description="Particle hydrodynamics of the ISM with SPH or DTFE densities "
        "(after Pelupessy 2005). Run 'hydro <command> --help' for details.")
    sub = parser.add_subparsers(dest="command", metavar="command")
    from .ism.cli import add_equilibrium_parser
    add_equilibrium_parser(sub)
    pm = sub.add_parser("export-mesh", help="write a snapshot's Delaunay tessellation for ParaView",
                        description="Tessellate the gas particles of an HDF5 snapshot (periodic if "
                        "its header has a BoxSize) and write a .vtu with point data (DTFE density, "
                        "velocity, mass and the snapshot's gas fields) and cell data (volume). "
                        "Units are the snapshot's code units (see its /Units group).")
    pm.add_argument("snapshot", help="HDF5 snapshot (GADGET/SWIFT layout)")
    pm.add_argument("out", help="output .vtu file")
    pm.add_argument("--backend", default="qhull", choices=["qhull", "cgal"],
                    help="tessellation backend (default qhull)")
    from .run import add_run_parsers
    add_run_parsers(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if args.command == "equilibrium":
        from .ism.cli import run_equilibrium
        return run_equilibrium(args)
    if args.command == "export-mesh":
        return _export_mesh(args)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
