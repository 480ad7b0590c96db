"""A snapshot read for galaxy diagnostics: gas and stars in physical units about the centre.

:func:`load` turns a snapshot (hydro.snapshot) into a :class:`Galaxy`, whose arrays are in

    positions, smoothing lengths    kpc (relative to ``centre``)
    velocities                      km/s (relative to ``vcentre``)
    masses                          Msun
    rho                             g cm^-3;   n_H  cm^-3 (hydrogen nuclei)
    u                               (km/s)^2 (specific thermal energy)
    T                               K;         x_e = n_e / n_H
    acc                             (km/s)^2 / kpc  (the particles' total acceleration)
    birth, age, time                Myr

The centre is the static halo's centre where the run has a halo, else the centre of mass of
all particles; ``vcentre`` is the mass-weighted mean velocity. Fields a run did not write
(no cooling: no T and x_e; no stars) are None, and ``notes`` says what was assumed.

Neutral hydrogen (seed: "HI from x_e" [L1062]):

    m_HI = m X_H (1 - x_e) (1 - f_H2),   clipped to [0, m X_H],
    X_H = 1 / (mass_HHe + Z mass_metals),   m_H2 = m X_H f_H2

the hydrogen mass fraction of the cooling model's abundances (hydro.ism.abundances; the mass
per H nucleus is m_H (mass_HHe + Z mass_metals), so n_H = rho X_H / m_H). x_e counts all
free electrons (also those of He and metals), so 1 - x_e slightly underestimates x_HI in
partly ionised gas; a run without ElectronFraction has its gas counted as neutral (noted).
f_H2 is the h2 effect's H2Fraction (extra "f_H2", "m_H2"; None without the effect).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..particles import DARK, GAS, STAR
from ..schema import InputError
from ..snapshot import open_snapshot
from ..units import KM, KPC, M_H, MSUN, MYR, UnitSystem

#: SSP metallicity when the run names none (its uv_field's Z, else 0.02 x the cooling Z)
DEFAULT_Z_SSP = 0.02


@dataclass
class Component:
    """Particles of one kind (module docstring for the units); optional fields are None."""
    pos: np.ndarray
    vel: np.ndarray
    mass: np.ndarray
    ids: np.ndarray
    acc: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.mass)


@dataclass
class Galaxy:
    """One snapshot for analysis; see the module docstring for units."""
    path: Path
    time: float                      # Myr
    units: UnitSystem
    params: dict
    state: dict
    centre: np.ndarray               # kpc, in the snapshot's frame
    vcentre: np.ndarray              # km/s
    gas: Component | None
    stars: Component | None
    X_H: float
    Z_ssp: float
    notes: list = field(default_factory=list)
    dark: Component | None = None    # a live dark halo (PartType1), if any
    pp_energy: float = 0.0           # energy held by live pressure particles [erg]

    # gas shortcuts (None where absent)
    def g(self, name):
        return None if self.gas is None else self.gas.extra.get(name)

    @property
    def effects(self) -> dict:
        """{effect name: its resolved parameters (code units)} from the snapshot's state."""
        sim = self.state.get("Simulation", {}) or {}
        return {e["name"]: {k: v for k, v in e.items() if k != "name"}
                for e in sim.get("effects", [])}


def snapshot_units(snap) -> UnitSystem:
    """The UnitSystem of a snapshot's /Units; InputError for a run without physical units."""
    u = snap.units
    name = u.get("UnitSystem", "none")
    if name == "none" or not u:
        raise InputError(f"{snap.path}: the run has no physical units ([units] system = "
                         "'none'); galaxy diagnostics need kpc, Msun, km/s: run the scene "
                         "with [units] system = \"code\"")
    L = float(u["Unit length in cgs (U_L)"])
    return UnitSystem(name, L, float(u["Unit mass in cgs (U_M)"]),
                      L / float(u["Unit time in cgs (U_t)"]))


def hydrogen_fraction(effects: dict) -> tuple[float, str | None]:
    """(X_H, note): hydrogen mass fraction of the cooling model's abundances and Z (module
    docstring); solar abundances with a note where the run has no cooling."""
    from ..ism.abundances import composition_constants
    c = effects.get("cooling")
    if c is None or c.get("model", "none") == "none":
        k = composition_constants("solar")
        return 1.0 / (k["mass_HHe"] + k["mass_metals"]), ("no cooling model: X_H of solar "
                                                          "abundances")
    k = composition_constants(c.get("abundances", "solar"))
    return 1.0 / (k["mass_HHe"] + float(c.get("Z", 1.0)) * k["mass_metals"]), None


def halo_effect(galaxy: "Galaxy"):
    """The run's static halo (hydro.effects.Halo, set up: ``.potential``, ``.centre`` in code
    units) rebuilt from the snapshot's parameters, or None without a halo."""
    from ..effects import make_effect
    params = galaxy.effects.get("halo")
    if params is None:
        return None
    h = make_effect("halo", params)
    h.setup(SimpleNamespace(units=galaxy.units, particles=SimpleNamespace(ndim=3)))
    return h


def load(path) -> Galaxy:
    """A snapshot as a :class:`Galaxy` (module docstring); InputError (one line) for an
    unreadable file, a run without physical units or a snapshot without gas and stars."""
    snap = open_snapshot(path)
    units = snapshot_units(snap)
    p = snap.particles(field_names=("Acceleration", "BirthTime", "Potential"))
    L, V = units.length / KPC, units.velocity / KM
    to_acc = units.velocity ** 2 / units.length * KPC / KM ** 2
    pos, vel, mass = p.pos * L, p.vel * V, p.mass * units.mass / MSUN
    notes = []
    gal = Galaxy(Path(path), snap.time * units.time / MYR, units, snap.params, snap.state,
                 np.zeros(3), np.zeros(3), None, None, 0.0, DEFAULT_Z_SSP, notes)
    eff = gal.effects
    halo = halo_effect(gal)
    if halo is not None:
        gal.centre = np.asarray(halo.centre, float) * L
    elif mass.sum() > 0:
        gal.centre = (mass[:, None] * pos).sum(axis=0) / mass.sum()
    gal.vcentre = (mass[:, None] * vel).sum(axis=0) / max(mass.sum(), 1e-300)
    acc = p.fields.get("Acceleration")
    for kind, attr in ((GAS, "gas"), (STAR, "stars"), (DARK, "dark")):
        s = p.kind == kind
        if not s.any():
            continue
        comp = Component(pos[s] - gal.centre, vel[s] - gal.vcentre, mass[s], p.ids[s],
                         None if acc is None else acc[s] * to_acc)
        if "Potential" in p.fields:
            comp.extra["phi"] = p.fields["Potential"][s] * V ** 2
        if kind == STAR:
            born = p.fields.get("BirthTime")
            birth = (np.full(s.sum(), np.nan) if born is None
                     else born[s] * units.time / MYR)
            comp.extra["birth"] = birth
            comp.extra["age"] = np.maximum(gal.time - birth, 0.0)
            unknown = int(np.isnan(birth).sum())
            if unknown:
                notes.append(f"{unknown} of {s.sum()} stars have no BirthTime (age unknown): "
                             "left out of the stellar light")
        setattr(gal, attr, comp)
    gal.pp_energy = _pp_energy(path) * units.energy
    if gal.gas is None and gal.stars is None:
        raise InputError(f"{path}: no gas and no star particles; nothing to analyse")
    gal.X_H, note = hydrogen_fraction(eff)
    if note:
        notes.append(note)
    uv = eff.get("uv_field")
    cool = eff.get("cooling")
    if uv is not None:
        gal.Z_ssp = float(uv["Z"])
    elif cool is not None and cool.get("model", "none") != "none":
        gal.Z_ssp = DEFAULT_Z_SSP * float(cool.get("Z", 1.0))
    if gal.gas is not None:
        e = gal.gas.extra
        rho = snap.gas("Density") * units.density
        e["rho"] = rho
        e["n_H"] = rho * gal.X_H / M_H
        e["h"] = snap.gas("SmoothingLength") * L
        e["u"] = snap.gas("InternalEnergy") * V ** 2
        for name, key in (("Temperature", "T"), ("ElectronFraction", "x_e")):
            try:
                e[key] = np.asarray(snap.gas(name), float)
            except KeyError:
                e[key] = None
        xe = e["x_e"]
        if xe is None:
            notes.append("no ElectronFraction: the gas is counted as neutral for HI")
            e["m_HI"] = gal.gas.mass * gal.X_H
        else:
            e["m_HI"] = gal.gas.mass * gal.X_H * np.clip(1.0 - xe, 0.0, 1.0)
        try:
            f2 = np.clip(np.asarray(snap.gas("H2Fraction"), float), 0.0, 1.0)
        except KeyError:
            f2 = None
        e["f_H2"] = f2
        if f2 is not None:
            e["m_H2"] = gal.gas.mass * gal.X_H * f2
            e["m_HI"] = e["m_HI"] * (1.0 - f2)
        if e["T"] is None:
            notes.append("no Temperature field (no cooling): phase diagrams, phase fractions, "
                         "the temperature cut and thermal line widths are skipped")
    return gal


def _pp_energy(path) -> float:
    """Sum of the PPEnergy [code units] of the derived PartType5 group (PP feedback's live
    pressure particles, hydro.effects.feedback), 0 without one."""
    import h5py
    with h5py.File(path, "r") as f:
        g = f.get("PartType5")
        return float(g["PPEnergy"][...].sum()) if g is not None and "PPEnergy" in g else 0.0


def snapshot_paths(run_dir) -> list[Path]:
    """The run folder's snapshot_NNNN.hdf5 in order; InputError when there are none."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: no such run folder; give the folder hydro run wrote "
                         "(its run.output or --out)")
    paths = sorted(run_dir.glob("snapshot_[0-9][0-9][0-9][0-9].hdf5"))
    if not paths:
        raise InputError(f"{run_dir}: no snapshot_NNNN.hdf5 in the folder; run the scene "
                         f"first (hydro run SCENE --out {run_dir}) or give its output folder")
    return paths


def cylindrical(pos, vel):
    """(R, z, v_R, v_phi, v_z) of positions [kpc] and velocities [km/s] about the z axis."""
    x, y, z = pos[:, 0], pos[:, 1], pos[:, 2]
    R = np.hypot(x, y)
    with np.errstate(invalid="ignore", divide="ignore"):
        cx, sy = np.where(R > 0, x / R, 1.0), np.where(R > 0, y / R, 0.0)
    vR = vel[:, 0] * cx + vel[:, 1] * sy
    vphi = -vel[:, 0] * sy + vel[:, 1] * cx
    return R, z, vR, vphi, vel[:, 2]


def star_first_positions(paths, centre=None):
    """(ids, positions (n, 3) [kpc]) of each star in the first of ``paths`` (snapshots, in
    order) that holds it, about ``centre`` (None: each snapshot's centre of mass): where a
    star formed, to within its drift over one snapshot interval (the event log has no
    positions). Reads only PartType4's ids and positions (and the masses for the centre)."""
    import h5py
    ids_all, pos_all = np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    for path in paths:
        with h5py.File(path, "r") as f:
            if "PartType4" not in f:
                continue
            ids = f["PartType4/ParticleIDs"][...].astype(np.int64)
            new = ~np.isin(ids, ids_all)
            if not new.any():
                continue
            L = float(f["Units"].attrs["Unit length in cgs (U_L)"]) / KPC
            c = centre if centre is not None else _centre_h5(f, L)
            ids_all = np.concatenate([ids_all, ids[new]])
            pos_all = np.vstack([pos_all, f["PartType4/Coordinates"][...][new] * L - c])
    return ids_all, pos_all


def _centre_h5(f, L):
    num = np.zeros(3)
    den = 0.0
    for g in ("PartType0", "PartType1", "PartType4"):
        if g in f:
            m = f[g]["Masses"][...]
            num += (m[:, None] * f[g]["Coordinates"][...]).sum(axis=0)
            den += m.sum()
    return num / den * L if den > 0 else np.zeros(3)
