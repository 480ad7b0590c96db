"""The ``hydro`` command line.

    hydro run SCENE [--set section.key=value ...] [--out DIR] [--resume]
    hydro sweep SCENE --grid section.key=V1,V2 [--grid ...] [--set ...] --out DIR
    hydro scenes
    hydro equilibrium --model D --g0 1.7 [--json]
    hydro export-mesh SNAPSHOT OUT.vtu | SNAPSHOT... OUT.xdmf
    hydro analyse RUN_DIR [--snapshots N ...] [--out DIR]

``hydro <command> --help`` explains each command and its units.
"""
from __future__ import annotations

import argparse
import sys

from .schema import InputError


def snapshot_mesh(path, backend="qhull"):
    """(time, Tessellation, point data) of a snapshot's gas particles, for mesh export.

    Point data: the DTFE density of this tessellation (eq. 7.4), velocity, mass and the
    snapshot's Density, InternalEnergy, Temperature and SmoothingLength where present.
    """
    from dtfe import Tessellation
    from .snapshot import open_snapshot
    snap = open_snapshot(path)
    p = snap.particles()
    gas = p.gas
    if gas.sum() < p.ndim + 1:
        raise InputError(f"{path}: {int(gas.sum())} gas particles, too few to tessellate "
                         f"(export-mesh needs at least {p.ndim + 1})")
    tess = Tessellation(p.pos[gas], box=snap.box, backend=backend)
    point = {"density_dtfe": tess.density(p.mass[gas]), "velocity": p.vel[gas],
             "mass": p.mass[gas]}
    for name in ("Density", "InternalEnergy", "Temperature", "SmoothingLength"):
        try:
            point[name] = snap.gas(name)
        except KeyError:
            pass
    return snap.time, tess, point


def _export_mesh(args) -> int:
    from dtfe import XdmfSeriesWriter, write_vtu
    from .snapshot import open_snapshot
    out = args.out
    for path in args.snapshot:          # every input is readable before anything is written
        open_snapshot(path)
    if out.endswith(".xdmf"):
        with XdmfSeriesWriter(out) as w:
            for path in args.snapshot:
                t, tess, point = snapshot_mesh(path, args.backend)
                w.add(t, tess, point_data=point)
                print(f"{path}: t = {t:.6g}, {tess.n} particles, {len(tess.simplices)} simplices")
        print(f"wrote {out} (+ {out[:-5]}.h5): {len(args.snapshot)} steps")
        return 0
    if not out.endswith(".vtu"):
        raise InputError(f"export-mesh: OUT must end in .vtu (one snapshot) or .xdmf (a "
                         f"series); got {out!r}")
    if len(args.snapshot) != 1:
        raise InputError(f"export-mesh: {len(args.snapshot)} snapshots given for one .vtu; "
                         "name an OUT.xdmf to write them as a time series")
    t, tess, point = snapshot_mesh(args.snapshot[0], args.backend)
    out = write_vtu(out, tess, point_data=point)
    print(f"wrote {out}: {tess.n} particles, {len(tess.simplices)} simplices"
          f"{' (periodic, ghosts ' + str(tess.stats.get('ghosts')) + ')' if tess.box is not None else ''}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="hydro", description="Particle hydrodynamics of the ISM with SPH or DTFE densities "
        "(after Pelupessy 2005). Run 'hydro <command> --help' for details.")
    sub = parser.add_subparsers(dest="command", metavar="command")
    from .ism.cli import add_equilibrium_parser
    add_equilibrium_parser(sub)
    from .ism.h2_cli import add_h2_parser
    add_h2_parser(sub)
    pm = sub.add_parser("export-mesh", help="write a snapshot's Delaunay tessellation for ParaView",
                        description="Tessellate the gas particles of an HDF5 snapshot (periodic if "
                        "its header has a BoxSize) and write a .vtu with point data (DTFE density, "
                        "velocity, mass and the snapshot's gas fields) and cell data (volume); "
                        "several snapshots and an OUT ending in .xdmf give a time series "
                        "(XDMF3 + HDF5, ParaView opens it as one dataset). Units are the "
                        "snapshot's code units (see its /Units group).")
    pm.add_argument("snapshot", nargs="+", help="HDF5 snapshot(s) (GADGET/SWIFT layout)")
    pm.add_argument("out", help="output .vtu (one snapshot) or .xdmf (a series)")
    pm.add_argument("--backend", default="qhull", choices=["qhull", "tetgen", "cgal"],
                    help="tessellation backend (default qhull)")
    from .run import add_run_parsers
    add_run_parsers(sub)
    from .sweep import add_sweep_parser
    add_sweep_parser(sub)
    from .analysis.report import add_analyse_parser
    add_analyse_parser(sub)
    return parser


def _dispatch(parser, args) -> int:
    if args.command is None:
        parser.print_help()
        return 2
    if args.command == "equilibrium":
        from .ism.cli import run_equilibrium
        return run_equilibrium(args)
    if args.command == "export-mesh":
        return _export_mesh(args)
    return args.func(args)


def main(argv=None) -> int:
    """Entry point of ``hydro``. Expected errors (bad scenes, keys, values, files, run
    folders: hydro.schema.InputError) print one line ``hydro: error: ...`` and return 2; a
    run that cannot continue (hydro.simulation.SimulationError) prints one line and returns
    1; anything else is a bug and keeps its traceback."""
    from .schema import InputError
    from .simulation import SimulationError
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _dispatch(parser, args)
    except InputError as e:
        print(f"hydro: error: {e}", file=sys.stderr)
        return 2
    except SimulationError as e:
        print(f"hydro: error: the run stopped: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
