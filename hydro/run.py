"""Running a scene: ``hydro run`` and ``hydro scenes``.

A run writes into its output folder:

    params.toml        the resolved scene (every default filled in)
    run.log            one line per ``log_every`` steps (the same as the live line)
    snapshot_NNNN.hdf5 snapshots (hydro.snapshot) at t = 0, every ``snapshot_every``, at the end
    STOP               create this file to stop the run cleanly (a snapshot is written first)

Ctrl-C also writes a snapshot before exiting. ``--resume`` continues from the last snapshot in
the folder; the particles then evolve exactly (bit for bit) as in a run straight through,
because a snapshot carries everything the next step uses: positions, velocities, entropies,
the last accelerations, entropy rates, signal velocities and smoothing lengths, the step
count and the random generator's state.
"""
from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from pathlib import Path

import numpy as np

from . import scene as S
from .estimators.base import DensityResult
from .forces import Forces
from .snapshot import Snapshot, write_snapshot
from .units import MYR

RUN_HELP = """\
Run a scene: a shipped scene's name (see 'hydro scenes') or a path to a TOML file.

Override any scene key with --set section.key=value (repeatable), e.g.
  --set ic.n=2000 --set run.t_end="5 Myr" --set hydro.estimator=dtfe
  --set effects.cooling.G0=10
Quantities take a number in the scene's units or a string with a unit ("0.6 kpc",
"15 Myr", "0.3 cm^-3", "1e4 K"). Unknown keys stop the run with the list of valid keys.

Outputs go to the scene's run.output folder (or --out): params.toml, run.log and HDF5
snapshots in the GADGET/SWIFT layout (open them in yt with hydro.snapshot.load_yt).
Create a file named STOP in the output folder, or press Ctrl-C, to stop cleanly with a
snapshot; --resume continues from the last snapshot.
"""


def _fmt_time(t, system):
    if system.name == "none":
        return f"{t:.4g}"
    return f"{system.to_cgs(t, 'time') / MYR:.4g} Myr"


def _fmt_duration(s):
    s = int(max(s, 0))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class Runner:
    """Drives a Simulation through a scene's run section (see module docstring)."""

    def __init__(self, resolved: dict, out: Path | None = None, resume=False, quiet=False):
        self.resolved = resolved
        self.out = Path(out or resolved["run"]["output"])
        self.out.mkdir(parents=True, exist_ok=True)
        self.quiet = quiet
        self.sim, self.q = S.build(resolved)
        self.t_end = self.q["run"]["t_end"]
        self.every = self.q["run"]["snapshot_every"]
        self.snap_index = 0
        self.next_snap = 0.0
        if resume:
            self._resume()
        else:
            (self.out / "params.toml").write_text(S.to_toml(resolved))
        self._stop_requested = False

    # ------------------------------------------------------------------ snapshots
    def snapshot_paths(self):
        return sorted(self.out.glob("snapshot_[0-9][0-9][0-9][0-9].hdf5"))

    def write_snapshot(self):
        sim = self.sim
        if sim.forces is None:
            sim.compute()
        p = sim.particles
        gas_fields = {"Density": sim.dens.rho, "SmoothingLength": sim.dens.h,
                      "InternalEnergy": p.entropy * sim.dens.rho ** (sim.gamma - 1) / (sim.gamma - 1),
                      "Acceleration": sim.acc, "EntropyRate": sim.forces.dAdt,
                      "SignalVelocity": sim.forces.vsig}
        effects_state = {e.name: e.state() for e in sim.effects if hasattr(e, "state")}
        state = {"Step": sim.step_count, "RNG": sim.rng.bit_generator.state,
                 "SnapshotIndex": self.snap_index, "NextSnapshot": self.next_snap,
                 "Effects": effects_state, "Simulation": sim.describe(),
                 "Timing": sim.timing}
        path = self.out / f"snapshot_{self.snap_index:04d}.hdf5"
        write_snapshot(path, p, sim.t, sim.box, sim.units, gas_fields, self.resolved, state)
        self.snap_index += 1
        return path

    def _resume(self):
        snaps = self.snapshot_paths()
        if not snaps:
            raise ValueError(f"--resume: no snapshot_NNNN.hdf5 in {self.out}")
        snap = Snapshot(snaps[-1])
        sim = self.sim
        p = snap.particles(field_names=list(sim.particles.fields))
        if p.n != sim.particles.n:
            raise ValueError(f"{snaps[-1]} has {p.n} particles, the scene {sim.particles.n}; "
                             "resume with the same scene and parameters")
        sim.particles = p
        sim.t = snap.time
        sim.step_count = int(snap.state["Step"])
        sim.rng.bit_generator.state = snap.state["RNG"]
        h = snap.gas("SmoothingLength")
        if sim.flip_correction:
            # the next step needs the Jacobian at these positions: recompute it (deterministic,
            # so identical to the one the uninterrupted run had)
            sim.dens = sim.estimator.compute(p.pos, p.mass, sim.box)
        else:
            sim.dens = DensityResult(rho=snap.gas("Density"), jacobian=None, pairs=None, h=h)
        sim.forces = Forces(acc=snap.gas("Acceleration"), dAdt=snap.gas("EntropyRate"),
                            vsig=snap.gas("SignalVelocity"), pressure=None, sound=None)
        sim.acc = sim.forces.acc
        if hasattr(sim.estimator, "_h_prev"):
            sim.estimator._h_prev = h
        for e in sim.effects:
            st = snap.state.get("Effects", {}).get(e.name)
            if st is not None and hasattr(e, "restore"):
                e.restore(st)
        self.snap_index = int(snap.state["SnapshotIndex"]) + 1
        self.next_snap = float(snap.state["NextSnapshot"])
        # a cadence snapshot is written before the next time is advanced: skip past it
        every = self.every if self.every else np.inf
        while self.next_snap <= sim.t * (1 + 1e-12):
            self.next_snap += every
        self._log(f"resumed from {snaps[-1].name} at t = {_fmt_time(sim.t, sim.units)}, "
                  f"step {sim.step_count}")

    # ------------------------------------------------------------------ progress
    def _log(self, line):
        with open(self.out / "run.log", "a") as fh:
            fh.write(line + "\n")
        if not self.quiet:
            print(line, file=sys.stderr, flush=True)

    def _status(self, dt, wall0, t0):
        sim = self.sim
        frac = min(sim.t / self.t_end, 1.0) if self.t_end > 0 else 1.0
        done = (sim.t - t0) / max(self.t_end - t0, 1e-300)
        wall = time.time() - wall0
        eta = wall * (1 - done) / done if done > 0 else float("nan")
        diag = {}
        for e in sim._hooks["diagnostics"]:
            diag.update(e.diagnostics(sim))
        extra = " ".join(f"{k}={v:.3g}" for k, v in diag.items())
        bar = "#" * int(20 * frac) + "." * (20 - int(20 * frac))
        return (f"[{bar}] {100 * frac:5.1f}% step {sim.step_count} t={_fmt_time(sim.t, sim.units)}"
                f" dt={_fmt_time(dt, sim.units)} N={sim.particles.n} {extra} "
                f"wall={_fmt_duration(wall)} ETA {_fmt_duration(eta) if eta == eta else '?'}")

    # ------------------------------------------------------------------ loop
    def _on_sigint(self, signum, frame):
        self._stop_requested = True

    def run(self, max_steps=None) -> int:
        sim = self.sim
        old = signal.signal(signal.SIGINT, self._on_sigint)
        try:
            if self.snap_index == 0:
                self.write_snapshot()
                self.next_snap = self.every if self.every else np.inf
            wall0, t0 = time.time(), sim.t
            log_every = self.q["run"]["log_every"]
            limit = max_steps or self.q["run"]["max_steps"]
            steps = 0
            while sim.t < self.t_end * (1 - 1e-12):
                target = min(self.t_end, self.next_snap)
                dt = min(sim.timestep(), target - sim.t)
                sim.step(dt)
                steps += 1
                if sim.t >= self.next_snap * (1 - 1e-12):
                    self.write_snapshot()
                    self.next_snap += self.every
                if steps % log_every == 0 or sim.t >= self.t_end * (1 - 1e-12):
                    self._log(self._status(dt, wall0, t0))
                if (self.out / "STOP").exists() or self._stop_requested:
                    path = self.write_snapshot()
                    self._log(f"stopped at t = {_fmt_time(sim.t, sim.units)}: wrote {path.name}; "
                              "continue with --resume")
                    (self.out / "STOP").unlink(missing_ok=True)
                    return 130 if self._stop_requested else 0
                if limit is not None and steps >= limit:
                    path = self.write_snapshot()
                    self._log(f"max_steps = {limit} reached at t = {_fmt_time(sim.t, sim.units)}"
                              f": wrote {path.name}; continue with --resume")
                    return 0
            if sim.t >= self.t_end * (1 - 1e-12) and not self._last_is_current():
                self.write_snapshot()
            self._log(f"done: t = {_fmt_time(sim.t, sim.units)} in {sim.step_count} steps; "
                      f"timing {json.dumps({k: round(v, 2) for k, v in sim.timing.items()})}")
            return 0
        finally:
            signal.signal(signal.SIGINT, old)

    def _last_is_current(self):
        snaps = self.snapshot_paths()
        return bool(snaps) and abs(Snapshot(snaps[-1]).time - self.sim.t) <= 1e-12 * max(abs(self.sim.t), 1)


def cmd_run(args) -> int:
    resolved = S.load(args.scene, args.set)
    runner = Runner(resolved, out=args.out, resume=args.resume, quiet=args.quiet)
    return runner.run()


def cmd_scenes(args) -> int:
    import tomllib
    for name, path in sorted(S.shipped_scenes().items()):
        with open(path, "rb") as fh:
            d = tomllib.load(fh).get("scene", {})
        print(f"{name:22s} {d.get('description', '')}")
    return 0


def add_run_parsers(sub):
    p = sub.add_parser("run", help="run a scene", description=RUN_HELP,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", help="shipped scene name or path to a scene TOML file")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene parameter (repeatable)")
    p.add_argument("--out", default=None, help="output folder (default: the scene's run.output)")
    p.add_argument("--resume", action="store_true", help="continue from the last snapshot in the output folder")
    p.add_argument("--quiet", action="store_true", help="no progress output on the terminal (the log is still written)")
    p.set_defaults(func=cmd_run)
    s = sub.add_parser("scenes", help="list the shipped scenes")
    s.set_defaults(func=cmd_scenes)
