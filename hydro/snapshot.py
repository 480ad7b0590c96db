"""HDF5 snapshots in the GADGET/SWIFT layout, written atomically, readable by yt.

Layout (format version FORMAT_VERSION):

    /Header     attrs BoxSize, NumPart_ThisFile, NumPart_Total, NumPart_Total_HighWord,
                MassTable, Time, Redshift (0), NumFilesPerSnapshot (1), Dimension,
                Flag_Sfr, Flag_Cooling, Flag_Feedback, Flag_StellarAge, Flag_Metals,
                Flag_DoublePrecision, Periodic
    /Units      attrs "Unit length in cgs (U_L)", "Unit mass in cgs (U_M)",
                "Unit time in cgs (U_t)", "Unit current in cgs (U_I)",
                "Unit temperature in cgs (U_T)" (SWIFT's names), and UnitSystem
    /Code       attrs Code ("dtfe-hydro"), Version, FormatVersion
    /Parameters attrs: the resolved run parameters (JSON text in attr "json")
    /PartType0  gas: Coordinates, Velocities, Masses, ParticleIDs, InternalEnergy, Density,
                SmoothingLength, Entropies, and every registered per-particle field
    /PartType1  dark matter (a live halo), /PartType4 stars, /PartType5 pressure particles:
                the same base fields and the per-particle fields (e.g. Acceleration)

Effects may add groups derived from the particles (``groups``: the feedback effect's live
pressure particles as PartType5, whose state the stars carry); such a group has the attr
DerivedFrom, is counted in NumPart for yt, and is not read back as particles.
    /State      attrs Step, RNG (JSON of numpy's bit-generator state), and run bookkeeping

Writes go to "<name>.tmp" and are renamed over the target only when complete, so a run
killed during a write leaves the previous snapshot intact. Units are the run's code units; a
snapshot opened in yt through ``load_yt`` gets them from /Units (yt's Gadget reader would
otherwise assume cosmological units).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np

from . import __version__
from .particles import GAS, PART_TYPE, Particles
from .units import UnitSystem

FORMAT_VERSION = 2       # 2: /State RunId (the run a snapshot belongs to)
_PART_TYPE = PART_TYPE


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    return str(o)


def write_snapshot(path, particles: Particles, time: float, box, units: UnitSystem,
                   gas_fields: dict | None = None, params: dict | None = None,
                   state: dict | None = None, fields: dict | None = None,
                   groups: dict | None = None, flags: dict | None = None):
    """Write one snapshot atomically (see module docstring). Returns the path.

    ``gas_fields`` (one value per gas particle, in the particles' order, e.g. Density,
    SmoothingLength, InternalEnergy) are written to PartType0 next to the particles'
    registered fields; ``fields`` (one value per particle, e.g. Acceleration) to every
    particle type's group; ``groups`` ({"PartTypeK": {dataset: array}}) are derived groups
    written as given (module docstring); ``flags`` ({"Flag_Sfr": 1, ...}) set the GADGET
    header flags (absent ones are 0).
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    D = particles.ndim
    counts = np.zeros(6, dtype=np.int64)
    for kind, ptype in _PART_TYPE.items():
        counts[ptype] = int((particles.kind == kind).sum())
    for name, data in (groups or {}).items():
        k = int(name.removeprefix("PartType"))
        if counts[k]:
            raise ValueError(f"derived group {name} clashes with particles of that type")
        counts[k] = len(data["Coordinates"])
    with h5py.File(tmp, "w") as f:
        h = f.create_group("Header")
        h.attrs["BoxSize"] = (np.zeros(D) if box is None else
                              np.broadcast_to(np.asarray(box, float), (D,)))
        h.attrs["Periodic"] = int(box is not None)
        h.attrs["NumPart_ThisFile"] = counts.astype(np.uint32)
        h.attrs["NumPart_Total"] = counts.astype(np.uint32)
        h.attrs["NumPart_Total_HighWord"] = np.zeros(6, dtype=np.uint32)
        h.attrs["MassTable"] = np.zeros(6)
        h.attrs["Time"] = float(time)
        h.attrs["Redshift"] = 0.0
        h.attrs["NumFilesPerSnapshot"] = 1
        h.attrs["Dimension"] = D
        h.attrs["Flag_DoublePrecision"] = 1
        for flag in ("Flag_Sfr", "Flag_Cooling", "Flag_Feedback", "Flag_StellarAge",
                     "Flag_Metals"):
            h.attrs[flag] = int(bool((flags or {}).get(flag, 0)))
        u = f.create_group("Units")
        u.attrs["Unit length in cgs (U_L)"] = units.length
        u.attrs["Unit mass in cgs (U_M)"] = units.mass
        u.attrs["Unit time in cgs (U_t)"] = units.time
        u.attrs["Unit current in cgs (U_I)"] = 1.0
        u.attrs["Unit temperature in cgs (U_T)"] = 1.0
        u.attrs["UnitSystem"] = units.name
        c = f.create_group("Code")
        c.attrs["Code"] = "dtfe-hydro"
        c.attrs["Version"] = __version__
        c.attrs["FormatVersion"] = FORMAT_VERSION
        f.create_group("Parameters").attrs["json"] = json.dumps(params or {}, default=_json_default)
        s = f.create_group("State")
        for k, v in (state or {}).items():
            s.attrs[k] = json.dumps(v, default=_json_default)
        for kind, ptype in _PART_TYPE.items():
            sel = particles.kind == kind
            if not sel.any():
                continue
            g = f.create_group(f"PartType{ptype}")
            g["Coordinates"] = particles.pos[sel]
            g["Velocities"] = particles.vel[sel]
            g["Masses"] = particles.mass[sel]
            g["ParticleIDs"] = particles.ids[sel]
            g["Entropies"] = particles.entropy[sel]
            for name, arr in {**particles.fields, **(fields or {})}.items():
                g[name] = np.asarray(arr)[sel]
            if kind == GAS:
                for name, arr in (gas_fields or {}).items():
                    arr = np.asarray(arr)
                    if len(arr) != sel.sum():
                        raise ValueError(f"gas field {name!r} has {len(arr)} entries for "
                                         f"{int(sel.sum())} gas particles")
                    g[name] = arr
        for name, data in (groups or {}).items():
            g = f.create_group(name)
            g.attrs["DerivedFrom"] = "effects"
            for key, arr in data.items():
                g[key] = np.asarray(arr)
        f.flush()
    os.replace(tmp, path)
    return path


class Snapshot:
    """A snapshot read back: particles, time, box, units, parameters and state."""

    def __init__(self, path):
        self.path = Path(path)
        with h5py.File(self.path, "r") as f:
            if "Header" not in f:
                raise ValueError(f"{self.path} is not a GADGET/SWIFT-layout snapshot (no Header)")
            h = f["Header"].attrs
            D = int(h.get("Dimension", 3))
            self.time = float(h["Time"])
            box = np.asarray(h["BoxSize"], dtype=float).reshape(-1)
            if box.size == 1:
                box = np.full(D, box[0])
            self.box = box if int(h.get("Periodic", 1)) and (box > 0).all() else None
            self.format_version = int(f["Code"].attrs.get("FormatVersion", 0)) if "Code" in f else 0
            if self.format_version > FORMAT_VERSION:
                raise ValueError(f"{self.path} has snapshot format {self.format_version}; this "
                                 f"code reads up to {FORMAT_VERSION}: upgrade dtfe-hydro")
            self.params = (json.loads(f["Parameters"].attrs["json"])
                           if "Parameters" in f and "json" in f["Parameters"].attrs else {})
            self.state = ({k: json.loads(v) for k, v in f["State"].attrs.items()}
                          if "State" in f else {})
            u = f["Units"].attrs if "Units" in f else {}
            self.units = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in u.items()}
            parts, self.gas_fields = [], {}
            for kind, ptype in _PART_TYPE.items():
                name = f"PartType{ptype}"
                if name not in f:
                    continue
                g = f[name]
                if "DerivedFrom" in g.attrs:
                    continue                       # e.g. pressure particles: not particles
                n = len(g["Coordinates"])
                base = {"Coordinates", "Velocities", "Masses", "ParticleIDs", "Entropies"}
                extra = {}
                for key in g.keys():
                    if key in base:
                        continue
                    extra[key] = g[key][...]
                vel = g["Velocities"][...] if "Velocities" in g else 0.0
                ent = g["Entropies"][...] if "Entropies" in g else np.ones(n)
                ids = g["ParticleIDs"][...] if "ParticleIDs" in g else None
                parts.append((kind, g["Coordinates"][...], vel, g["Masses"][...], ent, ids, extra))
            if not parts:
                raise ValueError(f"{self.path} holds no particles")
        self._parts = parts
        self.kinds = [p[0] for p in parts]       # the particle kinds present, in file order

    def particles(self, field_names=()) -> Particles:
        """All particles as a Particles object; ``field_names`` are carried as fields."""
        pos = np.vstack([p[1] for p in self._parts])
        n = len(pos)
        vel = np.vstack([np.broadcast_to(p[2], p[1].shape) for p in self._parts])
        mass = np.concatenate([p[3] for p in self._parts])
        ent = np.concatenate([p[4] for p in self._parts])
        kind = np.concatenate([np.full(len(p[1]), p[0], dtype=np.int8) for p in self._parts])
        ids = (np.concatenate([p[5] for p in self._parts]) if all(p[5] is not None for p in self._parts)
               else np.arange(n))
        fields = {}
        for name in field_names:
            if all(name in p[6] for p in self._parts):
                fields[name] = np.concatenate([p[6][name] for p in self._parts])
        return Particles(pos, vel, mass, ent, kind, ids, fields)

    def common_fields(self) -> list:
        """The datasets every particle group holds besides the base ones (the particles'
        registered fields and per-particle outputs such as Acceleration; with gas only,
        the gas outputs as well)."""
        names = [set(p[6]) for p in self._parts]
        return [k for k in self._parts[0][6] if all(k in n for n in names)]

    def gas(self, name):
        """A gas field by its dataset name (e.g. "Density")."""
        for kind, pos, vel, mass, ent, ids, extra in self._parts:
            if kind == GAS:
                if name in extra:
                    return extra[name]
                if name == "Masses":
                    return mass
                if name == "Coordinates":
                    return pos
        raise KeyError(f"no gas field {name!r} in {self.path}")


def open_snapshot(path) -> "Snapshot":
    """A Snapshot, or hydro.schema.InputError (one line: the file and what is wrong with it)
    for a missing, unreadable, non-HDF5, truncated or foreign file."""
    from .schema import InputError
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such snapshot file" if not p.exists() else
                         f"{path}: is a folder, not a snapshot file")
    if not h5py.is_hdf5(p):
        raise InputError(f"{path}: not an HDF5 file; give a snapshot_NNNN.hdf5 written by hydro run")
    try:
        return Snapshot(p)
    except (OSError, KeyError) as e:
        raise InputError(f"{path}: cannot be read as a snapshot ({str(e).splitlines()[0]}); the "
                         "file may be truncated: use an earlier snapshot") from None
    except ValueError as e:
        raise InputError(str(e)) from None


def load_yt(path):
    """Open a snapshot in yt with its own units (not yt's cosmological Gadget defaults)."""
    import yt
    with h5py.File(path, "r") as f:
        u = f["Units"].attrs
        unit_base = {"length": (float(u["Unit length in cgs (U_L)"]), "cm"),
                     "mass": (float(u["Unit mass in cgs (U_M)"]), "g"),
                     "velocity": (float(u["Unit length in cgs (U_L)"])
                                  / float(u["Unit time in cgs (U_t)"]), "cm/s")}
        box = np.asarray(f["Header"].attrs["BoxSize"], float).reshape(-1)
    bbox = np.array([[0.0, b] for b in box]) if (box > 0).all() else None
    return yt.load(str(path), unit_base=unit_base, bounding_box=bbox)
