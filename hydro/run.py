"""Running a scene: ``hydro run`` and ``hydro scenes``.

A run writes into its output folder:

    params.toml        [run_info] (the run's id, code version, start) and the resolved scene
                       (every default filled in); usable as a scene file itself
    run.log            one line per ``log_every`` steps (the same as the live line)
    snapshot_NNNN.hdf5 snapshots (hydro.snapshot) at t = 0, every ``snapshot_every``, at the end
    STOP               create this file to stop the run cleanly (a snapshot is written first)

Ctrl-C and SIGTERM (what batch schedulers send before they kill a job) also write a snapshot
and exit (status 130 / 143). A folder belongs to one run: a new run refuses a folder with
another run's files unless ``--overwrite``. ``--resume`` continues from the last snapshot in
the folder once the scene matches the saved params.toml (only the keys in RESUMABLE_KEYS may
change); the particles then evolve exactly (bit for bit) as in a run straight through,
because a snapshot carries everything the next step uses: positions, velocities, entropies,
the last accelerations, entropy rates, signal velocities and smoothing lengths, the step
count and the random generator's state.
"""
from __future__ import annotations

import argparse
import json
import secrets
import signal
import sys
import threading
import time
import tomllib
from pathlib import Path

import h5py
import numpy as np

from . import __version__, eventlog
from . import scene as S
from . import units as U
from .schema import InputError, show
from .estimators.base import DensityResult
from .forces import Forces
from .snapshot import Snapshot, write_snapshot
from .thermo import specific_energy
from .units import MYR

RUN_HELP = """\
Run a scene: a shipped scene's name (see 'hydro scenes') or a path to a TOML file (an
argument is a path when it ends in .toml or contains a '/').

Override any scene key with --set section.key=value (repeatable), e.g.
  --set ic.n=2000 --set run.t_end="5 Myr" --set hydro.estimator=dtfe
  --set effects.cooling.G0=10
Quantities take a number in the scene's units or a string with a unit ("0.6 kpc",
"15 Myr", "0.3 cm^-3", "1e4 K"). Unknown keys stop the run with the list of valid keys.

Outputs go to the scene's run.output folder (or --out): params.toml, run.log and HDF5
snapshots in the GADGET/SWIFT layout (open them in yt with hydro.snapshot.load_yt).
Create a file named STOP in the output folder, press Ctrl-C or send SIGTERM to stop
cleanly with a snapshot; --resume continues from the last snapshot. A folder holds one run:
a new run refuses a folder with another run's files (use --resume, --overwrite or --out).
Bad input stops with one line 'hydro: error: ...' and exit status 2.

Scene keys (section, key = default, meaning and allowed values):
"""


def _keys_help() -> str:
    from .effects import REGISTRY
    from .schema import help_text
    tables = {f"[{sec}]": S.SECTIONS[sec] for sec in S.SECTIONS}
    tables.update({f"[ic] with kind = {k!r}, also": keys for k, keys in S.IC_KEYS.items()})
    tables.update({f"[effects.{name}]": cls.schema for name, cls in REGISTRY.items()})
    return help_text(tables)


def _fmt_time(t, system):
    if system.name == "none":
        return f"{t:.4g}"
    return f"{system.to_cgs(t, 'time') / MYR:.4g} Myr"


def eta_seconds(t, t0, t_end, wall):
    """Wall seconds [s] left to reach t_end at this session's rate (t - t0) / wall (t, t0,
    t_end in one time unit, wall in s); NaN before the run has advanced."""
    done = (t - t0) / max(t_end - t0, 1e-300)
    return wall * (1 - done) / done if done > 0 else float("nan")


def _fmt_duration(s):
    s = int(max(s, 0))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


#: the per-particle datasets a snapshot holds besides the particles' registered fields (the
#: last two with block steps only)
PER_PARTICLE_OUTPUTS = ("Acceleration", "TimestepCap", "TimeBin", "TimeBinEnd")

#: keys that may differ between a run and its --resume (everything else must match)
RESUMABLE_KEYS = (("run", "t_end"), ("run", "snapshot_every"), ("run", "log_every"),
                  ("run", "max_steps"), ("run", "output"))
_RUN_FILES = ("params.toml", "run.log", "STOP")


def _flat(resolved: dict) -> dict:
    """{(section, key) or ("effects", name, key): value} without unset (None) values."""
    out = {}
    for sec, d in resolved.items():
        if sec == S.RUN_INFO:
            continue
        if sec == "effects":
            for name, p in d.items():
                out[("effects", name, "")] = True       # the effect itself
                out.update({("effects", name, k): v for k, v in p.items() if v is not None})
            continue
        out.update({(sec, k): v for k, v in d.items() if v is not None})
    return out


def scene_differences(saved: dict, now: dict, allowed=RESUMABLE_KEYS) -> list[str]:
    """Keys whose values differ between two resolved scenes (``allowed`` ones excepted)."""
    a, b = _flat(saved), _flat(now)
    diffs = []
    for k in sorted(set(a) | set(b), key=str):
        if k in allowed or a.get(k) == b.get(k):
            continue
        name = ".".join(x for x in k if x)
        if k[-1] == "":
            diffs.append(f"effect {k[1]}: {'listed' if k in a else 'absent'} in the saved run,"
                         f" {'listed' if k in b else 'absent'} now")
        else:
            diffs.append(f"{name}: saved {show(a.get(k))}, now {show(b.get(k))}")
    return diffs


def run_id_of(path: Path) -> tuple[str | None, float]:
    """(run id, time) of a snapshot, read from its attributes only (the id is None for
    snapshots of format 1); InputError if the file cannot be read."""
    try:
        with h5py.File(path, "r") as f:
            v = f["State"].attrs.get("RunId") if "State" in f else None
            t = float(f["Header"].attrs["Time"])
    except (OSError, KeyError) as e:
        raise InputError(f"{path} cannot be read as a snapshot ({e}); it may be truncated: "
                         "delete it to resume from the snapshot before it") from None
    return (json.loads(v) if v is not None else None), t


def header_flags(sim) -> dict:
    """The GADGET header flags of a snapshot from the effects the run has: Flag_Sfr (star
    formation), Flag_Cooling (a cooling model other than 'none'), Flag_Feedback (supernova
    feedback that gives energy), Flag_StellarAge (stars carry BirthTime). Flag_Metals stays 0:
    Z is a scene constant, not a particle field."""
    eff = {e.name: getattr(e, "params", {}) for e in sim.effects}
    fb = eff.get("feedback")
    return {"Flag_Sfr": "star_formation" in eff,
            "Flag_Cooling": eff.get("cooling", {}).get("model", "none") != "none",
            "Flag_Feedback": fb is not None and (fb.get("eps_sn", 0) > 0
                                                 or fb.get("energy") is not None),
            "Flag_StellarAge": "BirthTime" in sim.particles.fields}


class Runner:
    """Drives a Simulation through a scene's run section (see module docstring).

    A run folder belongs to one run: ``params.toml`` and every snapshot carry the run's id.
    A new run refuses a folder holding another run's files unless ``overwrite`` (which deletes
    them); ``resume`` checks the scene against the saved one (only RESUMABLE_KEYS may differ)
    and continues from the last snapshot. Both checks happen before the initial condition is
    built, and the folder is created only once the build has succeeded.

    ``progress``, if given, is called as progress(t, t_end, wall_s) with every progress line
    (t and run.t_end in code time units, wall_s the seconds since this session's run()
    began).
    """

    def __init__(self, resolved: dict, out: Path | None = None, resume=False, quiet=False,
                 overwrite=False, progress=None):
        self.resolved = resolved
        self.progress = progress
        self.out = Path(out or resolved["run"]["output"])
        self.quiet = quiet
        if resume and overwrite:
            raise InputError("--resume and --overwrite exclude each other: --resume continues "
                             "the run in the folder, --overwrite deletes it")
        start = None
        if resume:
            snap = self._read_resume_snapshot(self._check_resume())
            start = self._resume_start(snap)
        else:
            self._claim_folder(overwrite)
            self.run_id = time.strftime("%Y%m%dT%H%M%S") + "-" + secrets.token_hex(3)
        self.sim, self.q = S.build(resolved, start)
        self.t_end = self.q["run"]["t_end"]
        self.every = self.q["run"]["snapshot_every"]
        self.snap_index = 0
        self.next_snap = 0.0
        self.last_snapshot_time = None
        self._stop_signal = None
        self.out.mkdir(parents=True, exist_ok=True)
        info = {"id": self.run_id, "code_version": __version__,
                "created": time.strftime("%Y-%m-%dT%H:%M:%S")}
        if resume:
            info = {**info, **self._saved_info, "code_version": __version__}
        self.params = {S.RUN_INFO: info, **resolved}
        if resume:
            self._resume(snap)
        (self.out / "params.toml").write_text(S.to_toml(self.params))

    # ------------------------------------------------------------------ the run folder
    def snapshot_paths(self):
        return sorted(self.out.glob("snapshot_[0-9][0-9][0-9][0-9].hdf5"))

    def _describe_folder(self) -> str:
        snaps = self.snapshot_paths()
        run = ""
        if (self.out / "params.toml").exists():
            try:
                info = tomllib.loads((self.out / "params.toml").read_text()).get(S.RUN_INFO, {})
                run = f"run {info['id']}, " if "id" in info else ""
            except (tomllib.TOMLDecodeError, OSError):
                pass
        last = ""
        if snaps:
            try:
                last = f", the last at t = {_fmt_time(run_id_of(snaps[-1])[1], self._units())}"
            except InputError:
                last = ", the last unreadable"
        return f"{run}{len(snaps)} snapshot{'s' if len(snaps) != 1 else ''}{last}"

    def _units(self):
        return U.get_system(self.resolved["units"]["system"])

    def _claim_folder(self, overwrite):
        """Refuse (or, with overwrite, delete) another run's files in the output folder."""
        if not self.out.exists():
            return
        if not self.out.is_dir():
            raise InputError(f"output folder {self.out} is a file; choose another --out")
        theirs = [*self.snapshot_paths(), *self.out.glob("snapshot_*.hdf5.tmp"),
                  *self.out.glob("*_events.csv"),        # effects' event logs (hydro.eventlog)
                  *(self.out / n for n in _RUN_FILES if (self.out / n).exists())]
        if not theirs:
            return
        if not overwrite:
            raise InputError(f"{self.out} already holds a run ({self._describe_folder()}): "
                             "continue it with --resume, delete its files with --overwrite, or "
                             "choose another folder with --out")
        for path in theirs:
            path.unlink()

    def _check_resume(self) -> Path:
        """Everything --resume needs, checked before anything is built; returns the snapshot
        to continue from."""
        params = self.out / "params.toml"
        snaps = self.snapshot_paths() if self.out.is_dir() else []
        if not snaps or not params.exists():
            what = "no snapshot_NNNN.hdf5" if not snaps else "no params.toml"
            raise InputError(f"--resume: {what} in {self.out}; start the run without --resume"
                             " (or give the run's folder with --out)")
        try:
            saved = tomllib.loads(params.read_text())
        except tomllib.TOMLDecodeError as e:
            raise InputError(f"{params}: not valid TOML ({e}); it is written by hydro run: "
                             "restore it or start a new run") from None
        self._saved_info = saved.get(S.RUN_INFO, {})
        self.run_id = self._saved_info.get("id")
        if self.run_id is None:
            raise InputError(f"{params} has no [run_info] id (written by an older version); "
                             "start a new run in a new folder")
        # keys the code gained after the run started are absent from its params.toml: the
        # saved scene resolved with today's schema gives them their defaults (which is what
        # the run had, as the code's behaviour before a key existed is its default's)
        try:
            saved_now = S.resolve(saved, str(params))
        except (InputError, ValueError):
            saved_now = saved
        diffs = scene_differences(saved_now, self.resolved)
        if diffs:
            raise InputError(f"--resume: the scene differs from the run in {self.out}: "
                             f"{'; '.join(diffs)}. Resume with the saved parameters (e.g. "
                             f"'hydro run {params} --resume --out {self.out}') or start a new run"
                             f" in another folder; on resume only "
                             f"{', '.join('.'.join(k) for k in RESUMABLE_KEYS)} may change")
        for path in snaps:
            rid, _ = run_id_of(path)
            if rid != self.run_id:
                raise InputError(f"{self.out} mixes runs: {path.name} belongs to run {rid}, "
                                 f"params.toml to run {self.run_id}; move the stray files away")
        _, t_last = run_id_of(snaps[-1])
        t_end = S.quantities(self.resolved)["run"]["t_end"]
        if t_last >= t_end * (1 - 1e-12):
            raise InputError(f"--resume: the run in {self.out} has reached run.t_end = "
                             f"{show(self.resolved['run']['t_end'])} (last snapshot at t = "
                             f"{_fmt_time(t_last, self._units())}); to run further, raise "
                             "run.t_end (--set run.t_end=...)")
        self._saved_every = saved.get("run", {}).get("snapshot_every")
        return snaps[-1]

    # ------------------------------------------------------------------ snapshots
    def write_snapshot(self):
        sim = self.sim
        if sim.forces is None:
            sim.compute()
        p = sim.particles
        ng = sim.n_gas
        gas_fields = {"Density": sim.dens.rho, "SmoothingLength": sim.dens.h,
                      "InternalEnergy": specific_energy(p.entropy[:ng], sim.dens.rho, sim.gamma),
                      "EntropyRate": sim.forces.dAdt, "SignalVelocity": sim.forces.vsig}
        if sim.dens.f is not None:
            gas_fields["GradHFactor"] = sim.dens.f
        gas_fields.update(sim.estimator.restart_fields())
        effects_state = {e.name: e.state() for e in sim.effects if hasattr(e, "state")}
        state = {"RunId": self.run_id, "Step": sim.step_count, "RNG": sim.rng.bit_generator.state,
                 "ParticleFields": list(p.fields),
                 "SnapshotIndex": self.snap_index, "NextSnapshot": self.next_snap,
                 "Effects": effects_state, "Simulation": sim.describe(),
                 "Timing": sim.timing, "EffectTiming": sim.effect_timing}
        fields = {"Acceleration": sim.acc, "TimestepCap": sim._dt_cap}   # PER_PARTICLE_OUTPUTS
        if sim.blocks is not None:
            state["Blocks"] = sim.blocks.state()
            gas_fields["DensityRate"] = sim._rho_rate
            fields.update(TimeBin=sim.blocks.level, TimeBinEnd=sim.blocks.ti_end)
        for e in sim.effects:
            if hasattr(e, "take_events"):
                rows = e.take_events()
                if rows is not None:
                    eventlog.append(self.out / f"{e.name}_events.csv", rows)
        path = self.out / f"snapshot_{self.snap_index:04d}.hdf5"
        groups = {}
        for e in sim.effects:
            if hasattr(e, "snapshot_groups"):
                groups.update(e.snapshot_groups(sim))
        write_snapshot(path, p, sim.t, sim.box, sim.units, gas_fields, self.params, state,
                       fields=fields, groups=groups, flags=header_flags(sim))
        self.snap_index += 1
        self.last_snapshot_time = sim.t
        return path

    @staticmethod
    def _read_resume_snapshot(path) -> Snapshot:
        try:
            return Snapshot(path)
        except (OSError, ValueError) as e:
            raise InputError(f"{path} cannot be read ({e}); delete it to resume from the "
                             "snapshot before it") from None

    @staticmethod
    def _resume_start(snap: Snapshot):
        """(Particles, box) to build the resumed simulation on instead of the scene's initial
        condition, or None where the snapshot cannot tell its particle fields apart from
        its gas outputs (written before State/ParticleFields, with gas only): then the
        initial condition is built and replaced as before."""
        names = snap.state.get("ParticleFields")
        if names is None:
            if len(snap.kinds) < 2:
                return None
            names = [k for k in snap.common_fields() if k not in PER_PARTICLE_OUTPUTS]
        return snap.particles(field_names=names), snap.box

    def _resume(self, snap: Snapshot):
        path = snap.path
        sim = self.sim
        extra = list(PER_PARTICLE_OUTPUTS[:2] if sim.blocks is None else PER_PARTICLE_OUTPUTS)
        p = snap.particles(field_names=list(sim.particles.fields) + extra)
        acc = p.fields.pop("Acceleration")
        # older snapshots have no caps (none were pending then)
        cap = p.fields.pop("TimestepCap", None)
        sim._dt_cap = np.full(p.n, np.inf) if cap is None else np.array(cap)
        if sim.blocks is not None:
            sim.blocks.restore(snap.state["Blocks"], p.fields.pop("TimeBin"),
                               p.fields.pop("TimeBinEnd"))
            sim._rho_rate = (np.array(snap.gas("DensityRate")) if sim.n_gas else np.zeros(0))
            sim._t_rho = np.full(sim._rho_rate.size, snap.time)
            sim._needs_levels = False
        if p.n != sim.particles.n and not any(getattr(e, "creates_particles", False)
                                              for e in sim.effects):
            raise InputError(f"{path} has {p.n} particles, the scene {sim.particles.n}; "
                             "resume with the same scene and parameters")
        sim.particles = p
        sim.t = snap.time
        sim.step_count = int(snap.state["Step"])
        sim.rng.bit_generator.state = snap.state["RNG"]
        ng = sim.n_gas
        if ng == 0:                      # collisionless only: no gas fields in the snapshot
            sim._density()
            sim.forces = Forces(acc=acc[:0], dAdt=np.zeros(0), vsig=np.zeros(0), pressure=None,
                                sound=None)
        else:
            h = snap.gas("SmoothingLength")
            kept = {}
            for name in sim.estimator.restart_names:
                try:
                    kept[name] = snap.gas(name)
                except KeyError:                  # written by an older version
                    pass
            sim.estimator.restore_fields(kept)
            if sim.flip_correction:
                # the next step needs the Jacobian at these positions: recompute it
                # (deterministic, so identical to the one the uninterrupted run had)
                sim.dens = sim.estimator.compute(p.pos[:ng], p.mass[:ng], sim.box)
            else:
                sim.dens = DensityResult(rho=snap.gas("Density"), jacobian=None, pairs=None,
                                         h=h)
            sim.forces = Forces(acc=acc[:ng], dAdt=snap.gas("EntropyRate"),
                                vsig=snap.gas("SignalVelocity"), pressure=None, sound=None)
            if hasattr(sim.estimator, "restore"):
                # what the next substep of block steps keeps for its inactive particles
                sim.estimator.restore(snap.gas("Density"), h, snap.gas("GradHFactor"))
        sim.acc = acc
        for e in sim.effects:
            st = snap.state.get("Effects", {}).get(e.name)
            if st is not None and hasattr(e, "restore"):
                e.restore(st)
        for e in sim.effects:
            if hasattr(e, "take_events"):        # the log ends at this snapshot (eventlog)
                eventlog.truncate(self.out / f"{e.name}_events.csv", snap.time)
        self.snap_index = int(snap.state["SnapshotIndex"]) + 1
        self.last_snapshot_time = sim.t
        every = self.every if self.every else np.inf
        if self.resolved["run"]["snapshot_every"] != self._saved_every:
            self.next_snap = sim.t + every          # a new cadence counts from here
        else:
            self.next_snap = float(snap.state["NextSnapshot"])
        # a cadence snapshot is written before the next time is advanced: skip past it
        while self.next_snap <= sim.t * (1 + 1e-12):
            self.next_snap += every
        self._log(f"resumed run {self.run_id} from {path.name} at t = "
                  f"{_fmt_time(sim.t, sim.units)}, step {sim.step_count}")

    # ------------------------------------------------------------------ progress
    def _log(self, line):
        with open(self.out / "run.log", "a") as fh:
            fh.write(line + "\n")
        if not self.quiet:
            print(line, file=sys.stderr, flush=True)

    def _status(self, dt, wall0, t0):
        sim = self.sim
        frac = min(sim.t / self.t_end, 1.0) if self.t_end > 0 else 1.0
        wall = time.time() - wall0
        eta = eta_seconds(sim.t, t0, self.t_end, wall)
        diag = {}
        for e in sim._hooks["diagnostics"]:
            diag.update(e.diagnostics(sim))
        extra = " ".join(f"{k}={v:.3g}" for k, v in diag.items())
        if sim.blocks is not None:
            b = sim.blocks
            n_active = p_n = sim.particles.n
            if not isinstance(sim.active, slice):
                n_active = sim.active.size
            extra += (f" active={n_active}/{p_n} levels={int(b.level.min())}-"
                      f"{int(b.level.max())} updates={b.updates}")
        bar = "#" * int(20 * frac) + "." * (20 - int(20 * frac))
        return (f"[{bar}] {100 * frac:5.1f}% step {sim.step_count} t={_fmt_time(sim.t, sim.units)}"
                f" dt={_fmt_time(dt, sim.units)} N={sim.particles.n} {extra} "
                f"wall={_fmt_duration(wall)} ETA {_fmt_duration(eta) if eta == eta else '?'}")

    def _report(self, dt, wall0, t0):
        """The progress line (run.log, terminal) and the ``progress`` callback."""
        self._log(self._status(dt, wall0, t0))
        if self.progress is not None:
            self.progress(self.sim.t, self.t_end, time.time() - wall0)

    # ------------------------------------------------------------------ loop
    def _on_signal(self, signum, frame):
        self._stop_signal = signum

    def run(self, max_steps=None) -> int:
        """Step to run.t_end; returns the exit status (0 done or stopped by STOP/max_steps,
        128 + signal number after SIGINT or SIGTERM, each with a final snapshot)."""
        sim = self.sim
        # signal handlers can only be set in the main thread; elsewhere (a hydro sweep task
        # in a Dask worker thread) the STOP file is the way to stop cleanly
        old = ({s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
               if threading.current_thread() is threading.main_thread() else {})
        try:
            if self.snap_index == 0:
                self.write_snapshot()
                self.next_snap = self.every if self.every else np.inf
            wall0, t0 = time.time(), sim.t
            log_every = self.q["run"]["log_every"]
            limit = max_steps or self.q["run"]["max_steps"]
            steps = 0
            while sim.t < self.t_end * (1 - 1e-12):
                if sim.blocks is None:
                    target = min(self.t_end, self.next_snap)
                    dt = min(sim.timestep(), target - sim.t)
                    sim.step(dt)
                else:
                    dt = sim.step()
                steps += 1
                if not sim.synchronised:
                    # block steps: snapshots, stops and limits wait for the next point where
                    # all particles are in step (at the latest after dt_max)
                    if steps % log_every == 0:
                        self._report(dt, wall0, t0)
                    continue
                if sim.t >= self.next_snap * (1 - 1e-12):
                    self.write_snapshot()
                    self.next_snap += self.every
                if steps % log_every == 0 or sim.t >= self.t_end * (1 - 1e-12):
                    self._report(dt, wall0, t0)
                if (self.out / "STOP").exists() or self._stop_signal is not None:
                    path = self._final_snapshot()
                    why = ("STOP file" if self._stop_signal is None else
                           signal.Signals(self._stop_signal).name)
                    self._log(f"stopped by {why} at t = {_fmt_time(sim.t, sim.units)}: wrote "
                              f"{path.name}; continue with --resume")
                    (self.out / "STOP").unlink(missing_ok=True)
                    return 0 if self._stop_signal is None else 128 + self._stop_signal
                if limit is not None and steps >= limit:
                    path = self._final_snapshot()
                    self._log(f"max_steps = {limit} reached at t = {_fmt_time(sim.t, sim.units)}"
                              f": wrote {path.name}; continue with --resume")
                    return 0
            if sim.t >= self.t_end * (1 - 1e-12):
                self._final_snapshot()
            self._log(f"done: t = {_fmt_time(sim.t, sim.units)} in {sim.step_count} steps; "
                      f"timing {json.dumps({k: round(v, 2) for k, v in sim.timing.items()})}, "
                      f"effects {json.dumps({k: round(v, 2) for k, v in sim.effect_timing.items()})}")
            return 0
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def _final_snapshot(self):
        """Write a snapshot unless the last one written is of the current time."""
        t = self.sim.t
        if self.last_snapshot_time is not None and \
                abs(self.last_snapshot_time - t) <= 1e-12 * max(abs(t), 1):
            return self.out / f"snapshot_{self.snap_index - 1:04d}.hdf5"
        return self.write_snapshot()


def cmd_run(args) -> int:
    resolved = S.load(args.scene, args.set)
    runner = Runner(resolved, out=args.out, resume=args.resume, quiet=args.quiet,
                    overwrite=args.overwrite)
    return runner.run()


def cmd_scenes(args) -> int:
    import tomllib
    for name, path in sorted(S.shipped_scenes().items()):
        with open(path, "rb") as fh:
            d = tomllib.load(fh).get("scene", {})
        print(f"{name:22s} {d.get('description', '')}")
    return 0


def add_run_parsers(sub):
    p = sub.add_parser("run", help="run a scene", description=RUN_HELP + _keys_help(),
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", help="shipped scene name or path to a scene TOML file")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a scene parameter (repeatable)")
    p.add_argument("--out", default=None, help="output folder (default: the scene's run.output)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run in the output folder from its last snapshot (the scene "
                   "must match the saved params.toml; only run.t_end, run.snapshot_every, "
                   "run.log_every and run.max_steps may change)")
    p.add_argument("--overwrite", action="store_true",
                   help="delete another run's snapshots, params.toml and run.log in the output "
                   "folder before starting (without it such a folder is refused)")
    p.add_argument("--quiet", action="store_true", help="no progress output on the terminal (the log is still written)")
    p.set_defaults(func=cmd_run)
    s = sub.add_parser("scenes", help="list the shipped scenes")
    s.set_defaults(func=cmd_scenes)
