"""Particle state as a structure of arrays.

Every particle has a position, velocity, mass, entropic function A (P = A rho^gamma, seed
eq. 2.4-2.5; used for gas only), a kind (gas, star, pressure particle, dark matter) and a
unique id. The density estimators see the gas only; the other kinds are collisionless and feel
only the accelerations of effects (gravity, static potentials). Effects register extra per-particle fields by name
(``Particles.add_field``); they travel with the particles through snapshots and restarts.
Units are those of the simulation's unit system (hydro.units).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dtfe import arrays

GAS, STAR, PRESSURE, DARK = 0, 1, 2, 3
KIND_NAMES = {GAS: "gas", STAR: "star", PRESSURE: "pressure particle", DARK: "dark matter"}
#: GADGET/SWIFT particle type of each kind; also the order of the kinds in a simulation's
#: arrays and in snapshots (so that a restart sees the particles in the same order)
PART_TYPE = {GAS: 0, DARK: 1, STAR: 4, PRESSURE: 5}
#: PART_TYPE as an array indexed by kind (kind_rank[kind] is the particle type)
KIND_RANK = np.array([PART_TYPE[k] for k in range(len(PART_TYPE))], dtype=np.int64)


def _bad(mask):
    idx = np.flatnonzero(mask)
    head = ", ".join(str(int(i)) for i in idx[:8])
    return f"[{head}{', ...' if idx.size > 8 else ''}] ({idx.size} in all)"


@dataclass
class Particles:
    pos: np.ndarray               # (N, D) positions
    vel: np.ndarray               # (N, D) velocities
    mass: np.ndarray              # (N,) masses
    entropy: np.ndarray           # (N,) entropic function A = P / rho^gamma
    kind: np.ndarray = None       # (N,) int8: GAS, STAR, PRESSURE, DARK
    ids: np.ndarray = None        # (N,) int64 unique ids
    fields: dict = field(default_factory=dict)

    def __post_init__(self):
        # own, writable copies (inputs are never modified; scalars are broadcast)
        self.pos = np.array(self.pos, dtype=np.float64, order="C")
        n = len(self.pos)
        self.vel = np.array(np.broadcast_to(self.vel, self.pos.shape), dtype=np.float64, order="C")
        self.mass = np.array(np.broadcast_to(self.mass, (n,)), dtype=np.float64)
        self.entropy = np.array(np.broadcast_to(self.entropy, (n,)), dtype=np.float64)
        self.kind = (np.zeros(n, dtype=np.int8) if self.kind is None
                     else np.array(np.broadcast_to(self.kind, (n,)), dtype=np.int8))
        self.ids = (np.arange(n, dtype=np.int64) if self.ids is None
                    else np.array(self.ids, dtype=np.int64))
        self.validate()

    @property
    def n(self) -> int:
        return len(self.pos)

    @property
    def ndim(self) -> int:
        return self.pos.shape[1]

    @property
    def gas(self) -> np.ndarray:
        return self.kind == GAS

    def add_field(self, name: str, value=0.0, dtype=np.float64, shape=()):
        """Register a per-particle field (kept if it exists already)."""
        if name not in self.fields:
            self.fields[name] = np.full((self.n,) + tuple(shape), value, dtype=dtype)
        return self.fields[name]

    def validate(self):
        """Raise ValueError naming the offending particles for unphysical or malformed state."""
        if self.pos.ndim != 2 or self.pos.shape[1] not in (1, 2, 3):
            raise ValueError(f"positions must have shape (N, D), D <= 3; got {self.pos.shape}")
        for name, arr in (("positions", self.pos), ("velocities", self.vel)):
            bad = ~np.isfinite(arr).all(axis=1)
            if bad.any():
                raise ValueError(f"{name} of particles {_bad(bad)} are NaN or infinite")
        bad = ~np.isfinite(self.mass) | (self.mass <= 0)
        if bad.any():
            raise ValueError(f"particles {_bad(bad)} have zero, negative or non-finite mass; "
                             "every particle needs a positive mass")
        gas = self.kind == GAS
        bad = gas & (~np.isfinite(self.entropy) | (self.entropy <= 0))
        if bad.any():
            raise ValueError(f"gas particles {_bad(bad)} have zero, negative or non-finite "
                             "entropy A = P/rho^gamma; set a positive temperature or pressure")
        if not arrays.all_distinct(self.ids):
            raise ValueError("particle ids are not unique")
        for name, arr in self.fields.items():
            if len(arr) != self.n:
                raise ValueError(f"field {name!r} has {len(arr)} entries for {self.n} particles")

    @property
    def n_gas(self) -> int:
        return int(np.count_nonzero(self.kind == GAS))

    def gas_first(self) -> "Particles":
        """These particles ordered by kind as in PART_TYPE (gas first, stable within each
        kind); self if already so. The simulation keeps this order, so that gas quantities
        are the views [:n_gas]."""
        order = np.argsort(KIND_RANK[self.kind], kind="stable")
        if (order == np.arange(self.n)).all():
            return self
        return self.select(order)

    def copy(self) -> "Particles":
        return Particles(self.pos.copy(), self.vel.copy(), self.mass.copy(), self.entropy.copy(),
                         self.kind.copy(), self.ids.copy(),
                         {k: v.copy() for k, v in self.fields.items()})

    def select(self, mask) -> "Particles":
        return Particles(self.pos[mask], self.vel[mask], self.mass[mask], self.entropy[mask],
                         self.kind[mask], self.ids[mask],
                         {k: v[mask] for k, v in self.fields.items()})
