"""The one units module: physical constants (cgs), code unit systems and quantity parsing.

Code units (``CODE``): length kpc, mass Msun, velocity km/s. Derived:

    time      = kpc / (km/s)            = 3.0857e16 s = 0.9778 Gyr
    density   = Msun / kpc^3            = 6.768e-32 g cm^-3
    spec. en. = (km/s)^2                = 1e10 erg g^-1
    G         = 4.30091e-6 kpc (km/s)^2 / Msun

The dimensionless system (``NONE``) has every unit equal to 1 and G = 1; test problems
(Sod, Sedov) use it. Thermal physics (hydro.ism) works in cgs; conversion happens only at
the boundary, through ``UnitSystem.to_cgs`` / ``from_cgs``.

Quantities in scene files may be strings with units ("15 Myr", "0.6 kpc", "0.3 cm^-3");
``parse_quantity`` converts them to a unit system, checking the dimension.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

# --- physical constants, cgs (CODATA 2018 / IAU 2015) ---------------------------------
K_B = 1.380649e-16          # Boltzmann constant [erg K^-1]
M_P = 1.67262192e-24        # proton mass [g]
M_H = 1.6735575e-24         # hydrogen atom mass [g]
G_CGS = 6.67430e-8          # gravitational constant [cm^3 g^-1 s^-2]
EV = 1.602176634e-12        # electron volt [erg]
PC = 3.0856775814913673e18  # parsec [cm]
KPC = 1e3 * PC              # kiloparsec [cm]
MSUN = 1.98841e33           # solar mass [g] (IAU nominal GM_sun / G)
YR = 3.15576e7              # Julian year [s]
MYR = 1e6 * YR
GYR = 1e9 * YR
KM = 1e5                    # kilometre [cm]

# dimension vectors: (length, mass, time, temperature)
_BASE_UNITS: dict[str, tuple[float, tuple[int, int, int, int]]] = {
    "cm": (1.0, (1, 0, 0, 0)), "m": (1e2, (1, 0, 0, 0)), "km": (KM, (1, 0, 0, 0)),
    "pc": (PC, (1, 0, 0, 0)), "kpc": (KPC, (1, 0, 0, 0)), "Mpc": (1e6 * PC, (1, 0, 0, 0)),
    "au": (1.495978707e13, (1, 0, 0, 0)),
    "g": (1.0, (0, 1, 0, 0)), "kg": (1e3, (0, 1, 0, 0)), "Msun": (MSUN, (0, 1, 0, 0)),
    "mH": (M_H, (0, 1, 0, 0)), "mp": (M_P, (0, 1, 0, 0)),
    "s": (1.0, (0, 0, 1, 0)), "yr": (YR, (0, 0, 1, 0)), "kyr": (1e3 * YR, (0, 0, 1, 0)),
    "Myr": (MYR, (0, 0, 1, 0)), "Gyr": (GYR, (0, 0, 1, 0)),
    "K": (1.0, (0, 0, 0, 1)),
    "erg": (1.0, (2, 1, -2, 0)), "J": (1e7, (2, 1, -2, 0)), "eV": (EV, (2, 1, -2, 0)),
    "dyn": (1.0, (1, 1, -2, 0)),
}

DIMENSIONS: dict[str, tuple[int, int, int, int]] = {
    "dimensionless": (0, 0, 0, 0),
    "length": (1, 0, 0, 0),
    "mass": (0, 1, 0, 0),
    "time": (0, 0, 1, 0),
    "temperature": (0, 0, 0, 1),
    "velocity": (1, 0, -1, 0),
    "density": (-3, 1, 0, 0),
    "number_density": (-3, 0, 0, 0),
    "energy": (2, 1, -2, 0),
    "specific_energy": (2, 0, -2, 0),
    "pressure": (-1, 1, -2, 0),
    "rate": (0, 0, -1, 0),
}


@dataclass(frozen=True)
class UnitSystem:
    """A mechanical unit system given by its length, mass and velocity units in cgs.

    Temperature is always in K. ``G`` is Newton's constant in these units
    (``NONE`` sets G = 1 by definition).
    """

    name: str
    length: float      # [cm]
    mass: float        # [g]
    velocity: float    # [cm s^-1]
    G_override: float | None = None

    @property
    def time(self) -> float:
        """Time unit [s]."""
        return self.length / self.velocity

    @property
    def density(self) -> float:
        """Mass density unit [g cm^-3]."""
        return self.mass / self.length**3

    @property
    def energy(self) -> float:
        """Energy unit [erg]."""
        return self.mass * self.velocity**2

    @property
    def specific_energy(self) -> float:
        """Specific energy unit [erg g^-1]."""
        return self.velocity**2

    @property
    def G(self) -> float:
        """Gravitational constant in this system."""
        if self.G_override is not None:
            return self.G_override
        return G_CGS * self.mass * self.time**2 / self.length**3

    def unit_of(self, dimension: str | tuple[int, int, int, int]) -> float:
        """Size in cgs of this system's unit of ``dimension``."""
        L, M, T, K = DIMENSIONS[dimension] if isinstance(dimension, str) else dimension
        return self.length**L * self.mass**M * self.time**T

    def to_cgs(self, value, dimension):
        """Convert ``value`` from this system to cgs."""
        return value * self.unit_of(dimension)

    def from_cgs(self, value, dimension):
        """Convert ``value`` from cgs to this system."""
        return value / self.unit_of(dimension)

    def describe(self) -> dict:
        """Unit sizes in cgs, as written into snapshots (GADGET/SWIFT style)."""
        return {
            "name": self.name,
            "UnitLength_in_cm": self.length,
            "UnitMass_in_g": self.mass,
            "UnitVelocity_in_cm_per_s": self.velocity,
            "UnitTime_in_s": self.time,
            "UnitTemp_in_cgs": 1.0,
            "GravitationalConstant": self.G,
        }


CODE = UnitSystem("kpc-Msun-km/s", KPC, MSUN, KM)
NONE = UnitSystem("none", 1.0, 1.0, 1.0, G_override=1.0)
G_CODE = CODE.G  # Newton's constant in code units, 4.30092e-6 kpc (km/s)^2 / Msun
SYSTEMS = {"code": CODE, "kpc-msun-kms": CODE, "none": NONE}


def get_system(name: str) -> UnitSystem:
    """Look up a unit system by name ("code" or "none")."""
    key = name.lower()
    if key not in SYSTEMS:
        raise ValueError(f"unknown unit system {name!r}; valid names: {sorted(SYSTEMS)}")
    return SYSTEMS[key]


_TOKEN = re.compile(r"([A-Za-z]+)(?:\^?(-?\d+))?")


def _parse_unit(expr: str) -> tuple[float, tuple[int, ...]]:
    """Parse a unit expression such as "km/s", "cm^-3", "Msun pc^-3", "erg/s/cm^3"."""
    scale, dims = 1.0, [0, 0, 0, 0]
    parts = expr.replace("*", " ").split("/")
    for k, part in enumerate(parts):
        sign = 1 if k == 0 else -1
        for tok in part.split():
            m = _TOKEN.fullmatch(tok)
            if not m or m.group(1) not in _BASE_UNITS:
                raise ValueError(
                    f"unknown unit {tok!r} in {expr!r}; known units: {sorted(_BASE_UNITS)}")
            f, d = _BASE_UNITS[m.group(1)]
            p = sign * int(m.group(2) or 1)
            scale *= f**p
            dims = [a + p * b for a, b in zip(dims, d)]
    return scale, tuple(dims)


def parse_quantity(value, dimension: str, system: UnitSystem) -> float:
    """Return ``value`` in ``system`` units of ``dimension``.

    ``value`` is a number (already in ``system`` units) or a string "<number> <unit>".
    A string whose unit has the wrong dimension raises ValueError naming both.
    """
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"expected a number or a string with a unit, got {value!r}")
    text = value.strip()
    m = re.match(r"^([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*)$", text)
    if not m:
        raise ValueError(f"cannot read {value!r} as '<number> <unit>'")
    number, unit = float(m.group(1)), m.group(2).strip()
    if not unit:
        return number
    want = DIMENSIONS[dimension]
    scale, dims = _parse_unit(unit)
    if dims != want:
        names = [k for k, v in DIMENSIONS.items() if v == dims and k != "rate"]
        got = (f"a {names[0].replace('_', ' ')}" if names else
               f"of dimension {dims} (length, mass, time, temperature)")
        raise ValueError(f"{value!r} is {got}, not a {dimension.replace('_', ' ')}")
    cgs = number * scale
    if dimension == "temperature":
        return cgs
    return system.from_cgs(cgs, dimension)


def temperature_to_specific_energy(T, mu, gamma=5.0 / 3.0):
    """u = k_B T / ((gamma - 1) mu m_H)  [erg g^-1] for temperature T [K]."""
    return K_B * T / ((gamma - 1.0) * mu * M_H)


def specific_energy_to_temperature(u, mu, gamma=5.0 / 3.0):
    """T = (gamma - 1) mu m_H u / k_B  [K] for specific internal energy u [erg g^-1]."""
    return (gamma - 1.0) * mu * M_H * u / K_B


__all__ = [
    "K_B", "M_P", "M_H", "G_CGS", "EV", "PC", "KPC", "MSUN", "YR", "MYR", "GYR", "KM",
    "UnitSystem", "CODE", "NONE", "G_CODE", "get_system", "parse_quantity",
    "temperature_to_specific_energy", "specific_energy_to_temperature"
]
