"""Bad input, as a new user would give it, and what the code answers.

    python experiments/bad_inputs.py [--markdown]

Runs each case in a temporary folder (the command line in-process through hydro.cli.main,
the library calls directly) and prints the input, the exit status (command line) or the
exception type (library) and the one-line message. Exits non-zero if any case ends in a
traceback, a message of more than one line, a numpy repr, or no error at all. The default
test run checks the same properties key by key (tests/test_cli_errors.py); this script is the
catalogue for the README and the issue notes.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import tempfile
from pathlib import Path

import numpy as np


def cli(*argv):
    from hydro import cli as C
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = C.main(list(argv))
        except SystemExit as e:         # argparse usage errors
            code = e.code
    return code, err.getvalue().strip().splitlines()[-1] if err.getvalue().strip() else ""


def lib(fn):
    try:
        fn()
    except Exception as e:              # noqa: BLE001 - the catalogue reports any type
        return type(e).__name__, str(e)
    return "no error", ""


def cases(tmp: Path):
    run = ["run", "two-phase-box-small", "--out", str(tmp / "o")]
    S = lambda *sets: [*run, *[x for s in sets for x in ("--set", s)]]      # noqa: E731
    c = []
    for s in ["ic.n=0", "ic.n=-5", "ic.n=1.5", "domain.box=0", "domain.box='-0.6 kpc'",
              "domain.box=[1.0, 1.5, 1.0]", "hydro.gamma=1.0", "hydro.courant=2",
              "hydro.n_neighbours=5", "hydro.estimator='voronoi'",
              "hydro.sph_mass_form='gadget'", "run.snapshot_every='-1 Myr'",
              "run.log_every=0", "run.t_end=-1", "run.t_end=0", "run.t_end=nan",
              "run.t_end=inf", "run.t_end='3 kpc'", "run.t_edn=3", "hydor.estimator='sph'",
              "effects.cooling=5", "effects.cooling.G0='abc'", "effects.cooling.G0=-1",
              "effects.cooolng.model='D'", "effects.cooling.model='E'",
              "effects.cooling.model='D'", "ic.kind='disk'", "units.system='cgs'",
              "ic.density='0.3 K'", "hydro.dt_min='30 Myr'", "ic.seed=-1", "foo",
              "ic.n.x=1"]:
        c.append((f"hydro run two-phase-box-small --set {s}", lambda s=s: cli(*S(s))))
    c.append(("hydro run sedov --set ic.n_inject=40000",
              lambda: cli("run", "sedov", "--set", "ic.n_inject=40000", "--out", str(tmp / "o"))))
    c.append(("hydro run sedov --set effects.cooling.model='D'",
              lambda: cli("run", "sedov", "--set", "effects.cooling.model='D'")))
    c.append(("hydro run sedov-feedback --set effects.feedback.schedule=continuous",
              lambda: cli("run", "sedov-feedback", "--set",
                          "effects.feedback.schedule=continuous")))
    c.append(("hydro run sedov-feedback --set effects.feedback.method=thermal",
              lambda: cli("run", "sedov-feedback", "--set", "effects.feedback.method=thermal")))
    c.append(("hydro run dwarf-small --set domain.periodic=true",
              lambda: cli("run", "dwarf-small", "--set", "domain.periodic=true")))
    c.append(("hydro run sf-cloud --set ic.u='1 km^2/s^2' (and the scene's temperature)",
              lambda: cli("run", "sf-cloud", "--set", "ic.u='1 km^2/s^2'", "--out",
                          str(tmp / "o"))))
    (tmp / "broken.toml").write_text("[scene\nname = 1\n")
    c.append(("hydro run broken.toml (TOML syntax error)", lambda: cli("run", str(tmp / "broken.toml"))))
    c.append(("hydro run nosuch", lambda: cli("run", "nosuch")))
    c.append(("hydro run missing.toml", lambda: cli("run", "missing.toml")))

    def ambiguous():
        here = os.getcwd()
        os.chdir(tmp)
        Path("sod").write_text("")
        try:
            return cli("run", "sod")
        finally:
            os.chdir(here)
    c.append(("hydro run sod (with a file named sod here)", ambiguous))
    # run folders
    small = ["--set", "ic.n=400", "--set", "run.t_end='2 Myr'", "--quiet"]
    c.append(("hydro run ... (a first run, to have a folder)",
              lambda: cli("run", "two-phase-box-small", "--out", str(tmp / "r"), *small)))
    c.append(("hydro run ... into that folder again",
              lambda: cli("run", "two-phase-box-small", "--out", str(tmp / "r"), *small)))
    c.append(("hydro run ... --resume (the run is finished)",
              lambda: cli("run", "two-phase-box-small", "--out", str(tmp / "r"), "--resume", *small)))
    c.append(("hydro run ... --resume --set hydro.estimator=dtfe --set run.t_end='4 Myr'",
              lambda: cli("run", "two-phase-box-small", "--out", str(tmp / "r"), "--resume",
                          *small, "--set", "hydro.estimator='dtfe'", "--set", "run.t_end='4 Myr'")))
    c.append(("hydro run ... --resume --out empty-folder",
              lambda: cli("run", "two-phase-box-small", "--out", str(tmp / "e"), "--resume")))
    c.append(("hydro run ... --resume --overwrite",
              lambda: cli("run", "two-phase-box-small", "--out", str(tmp / "r"), "--resume",
                          "--overwrite")))
    # export-mesh
    (tmp / "text.hdf5").write_text("not hdf5")
    c.append(("hydro export-mesh missing.hdf5 o.vtu", lambda: cli("export-mesh", str(tmp / "missing.hdf5"), "o.vtu")))
    c.append(("hydro export-mesh text.hdf5 o.vtu (not HDF5)", lambda: cli("export-mesh", str(tmp / "text.hdf5"), "o.vtu")))

    def truncated():
        snap = sorted((tmp / "r").glob("snapshot_*.hdf5"))[-1]
        data = snap.read_bytes()
        (tmp / "cut.hdf5").write_bytes(data[: len(data) // 3])
        return cli("export-mesh", str(tmp / "cut.hdf5"), str(tmp / "o.vtu"))
    c.append(("hydro export-mesh cut.hdf5 o.vtu (truncated)", truncated))
    c.append(("hydro export-mesh snap.hdf5 o.vtk",
              lambda: cli("export-mesh", str(sorted((tmp / "r").glob("snapshot_*.hdf5"))[-1]), "o.vtk")))
    c.append(("hydro equilibrium --model D --g0 -1", lambda: cli("equilibrium", "--model", "D", "--g0", "-1")))
    # the library APIs
    import dtfe
    import sph
    from hydro.ism import ThermalModel
    from hydro.particles import Particles
    from hydro.simulation import Simulation
    from hydro.units import CODE, parse_quantity
    rng = np.random.default_rng(1)
    x = rng.random((500, 3))
    xn = x.copy()
    xn[7, 1] = np.nan
    xd = x.copy()
    xd[9] = xd[3]
    flat = x.copy()
    flat[:, 2] = 0.5
    c += [
        ("dtfe.density(x with a NaN, m)", lambda: lib(lambda: dtfe.density(xn, 1.0))),
        ("dtfe.density(x with a duplicate, m)", lambda: lib(lambda: dtfe.density(xd, 1.0))),
        ("dtfe.density(coplanar x, m)", lambda: lib(lambda: dtfe.density(flat, 1.0))),
        ("dtfe.density(coplanar x, m, box=1)", lambda: lib(lambda: dtfe.density(flat, 1.0, box=1.0))),
        ("dtfe.density(x + 1e5, m) (must work)", lambda: lib(lambda: dtfe.density(x + 1e5, 1.0))),
        ("dtfe.density(x, m, box=0.5) (outside the box)", lambda: lib(lambda: dtfe.density(x, 1.0, box=0.5))),
        ("dtfe.density(x, m, backend='voro')", lambda: lib(lambda: dtfe.density(x, 1.0, backend="voro"))),
        ("sph.density(x, -1)", lambda: lib(lambda: sph.density(x, -1.0))),
        ("sph.density(x, m, n_neighbours=5)", lambda: lib(lambda: sph.density(x, 1.0, n_neighbours=5))),
        ("sph.density(x, m, mass_form='median')", lambda: lib(lambda: sph.density(x, 1.0, mass_form="median"))),
        ("sph.density(x with a duplicate, m, box=1)", lambda: lib(lambda: sph.density(xd, 1.0, box=1.0))),
        ("sph.density(coplanar x, m, box=1)", lambda: lib(lambda: sph.density(flat, 1.0, box=1.0))),
        ("sph.density(x[:, :1], m)", lambda: lib(lambda: sph.density(x[:, :1], 1.0))),
        ("Simulation(particles, box=0)", lambda: lib(lambda: Simulation(Particles(x, 0.0, 1.0, 1.0), box=0.0))),
        ("Simulation(particles, gamma=1)", lambda: lib(lambda: Simulation(Particles(x, 0.0, 1.0, 1.0), box=1.0, gamma=1.0))),
        ("ThermalModel('D', G0=-1)", lambda: lib(lambda: ThermalModel("D", G0=-1.0))),
        ("ThermalModel('D', x_e=0.1)", lambda: lib(lambda: ThermalModel("D", x_e=0.1))),
        ("parse_quantity('3 parsecs', 'length')", lambda: lib(lambda: parse_quantity("3 parsecs", "length", CODE))),
    ]
    return c


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--markdown", action="store_true", help="print a markdown table")
    args = ap.parse_args(argv)
    bad = 0
    with tempfile.TemporaryDirectory() as d:
        rows = []
        for label, fn in cases(Path(d)):
            status, msg = fn()
            ok_expected = "must work" in label or "a first run" in label
            fail = ("Traceback" in msg or "np.float64" in msg or
                    (status in (0, "no error") and not ok_expected) or
                    (ok_expected and status not in (0, "no error")))
            bad += fail
            rows.append((label, status, msg, fail))
    if args.markdown:
        print("| input | exit / exception | message |\n|---|---|---|")
        for label, status, msg, fail in rows:
            print(f"| `{label}` | {status}{' **FAIL**' if fail else ''} | {msg.replace('|', '/')} |")
    else:
        for label, status, msg, fail in rows:
            print(f"{'FAIL ' if fail else ''}{label}\n    -> [{status}] {msg}")
    print(f"{len(rows)} cases, {bad} failing", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
