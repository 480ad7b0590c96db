"""Chemical abundance sets of the ISM model (seed ch. 2.3, Table 4.1; Fi's element module).

Abundances are by number relative to hydrogen, in the element order of ``ELEMENTS``
(H, He, C, N, O, Ne, Si, Fe). The solar set is Grevesse & Sauval (1998, Space Sci. Rev. 85,
161) as rounded in Fi; the scaled and depleted sets are the ones the seed uses in
Figs. 2.3, 2.9, 2.10 and 2.16.

Metallicity convention used throughout ``hydro.ism``: ``Z`` is dimensionless, in units of
the *abundance set* (Z = 1 means "the set as tabulated"). The metal abundances used for
cooling and for the C/Si/Fe electron floor are ``Z * A_X(set)``; helium is never scaled.
The dust-to-gas ratio that enters the photoelectric heating (seed eq. 2.15, factor Z/Zsun)
is ``Z * SET_METALLICITY[set]``, i.e. the set's nominal metallicity relative to solar
(1 for the solar and depleted sets, 2.5 / 0.2 / 0.1 for the scaled ones). With the default
solar set the two coincide with the seed's Z/Zsun.
"""
from __future__ import annotations

import numpy as np

ELEMENTS = ("H", "He", "C", "N", "O", "Ne", "Si", "Fe")
I_H, I_HE, I_C, I_N, I_O, I_NE, I_SI, I_FE = range(8)
METALS = ELEMENTS[2:]

#: atomic weights [amu] in ELEMENTS order (Fi's element module)
ATOMIC_WEIGHT = np.array([1.0079, 4.0026, 12.011, 14.007, 15.999, 20.18, 28.086, 55.845])

#: solar metallicity by mass of the solar set (Fi), for reference only
SOLAR_Z_MASS = 0.01545

#: elements with a first ionization potential below 13.6 eV, assumed at least singly
#: ionized by the interstellar FUV field (seed ch. 2.3.1)
LOW_IP_ELEMENTS = ("C", "Si", "Fe")

ABUNDANCE_SETS: dict[str, tuple[float, ...]] = {
    #               H    He     C        N        O        Ne       Si       Fe
    "solar":     (1.0, 0.085, 3.31e-4, 8.3e-5, 6.76e-4, 1.2e-4, 3.55e-5, 3.2e-5),
    "2.5-solar": (1.0, 0.085, 8.28e-4, 2.1e-4, 1.67e-3, 3.0e-4, 8.88e-5, 8.0e-5),
    "0.2-solar": (1.0, 0.085, 6.62e-5, 1.66e-5, 1.33e-4, 2.4e-5, 7.1e-6, 6.4e-6),
    "0.1-solar": (1.0, 0.085, 3.31e-5, 8.3e-6, 6.76e-5, 1.2e-5, 3.55e-6, 3.2e-6),
    "FeSi-depl": (1.0, 0.085, 3.31e-4, 8.3e-5, 6.76e-4, 1.2e-4, 1.18e-6, 1.07e-6),
    "C-depl":    (1.0, 0.085, 1.1e-5, 8.3e-5, 6.76e-4, 1.2e-4, 3.55e-5, 3.2e-5),
}

#: nominal metallicity of each set relative to solar (dust-to-gas scaling of eq. 2.15)
SET_METALLICITY: dict[str, float] = {
    "solar": 1.0, "2.5-solar": 2.5, "0.2-solar": 0.2, "0.1-solar": 0.1,
    "FeSi-depl": 1.0, "C-depl": 1.0,
}


def check_set_name(name: str) -> str:
    """Return ``name`` if it is a known abundance set, else raise ValueError listing them."""
    if name not in ABUNDANCE_SETS:
        raise ValueError(f"unknown abundance set {name!r}; valid names: {list(ABUNDANCE_SETS)}")
    return name


def abundances(name: str = "solar", Z: float = 1.0) -> np.ndarray:
    """Number abundances A_X = n_X / n_H of set ``name`` with metals scaled by ``Z``.

    Helium is not scaled. Returns an array in ``ELEMENTS`` order.
    """
    check_set_name(name)
    if not np.isfinite(Z) or Z < 0:
        raise ValueError(f"metallicity Z = {Z!r} must be finite and >= 0 (units of the set)")
    a = np.array(ABUNDANCE_SETS[name], dtype=float)
    a[2:] *= Z
    return a


def composition_constants(name: str = "solar") -> dict[str, float]:
    """Per-set constants that the rate kernels need, for Z = 1 (metal terms scale with Z).

    y_He        n_He / n_H
    metals      sum of metal number abundances (particles per H nucleus)
    low_ip      A_C + A_Si + A_Fe: electrons per H from the FUV-ionized metals (x_e floor)
    mass_HHe    mass per H nucleus of H + He, in units of m_H (1 + y_He w_He / w_H)
    mass_metals mass per H nucleus of the metals, in units of m_H
    dust        SET_METALLICITY[name] (dust-to-gas relative to solar)
    """
    a = np.array(ABUNDANCE_SETS[check_set_name(name)], dtype=float)
    w = ATOMIC_WEIGHT / ATOMIC_WEIGHT[I_H]
    return {
        "y_He": float(a[I_HE]),
        "metals": float(a[2:].sum()),
        "low_ip": float(sum(a[ELEMENTS.index(e)] for e in LOW_IP_ELEMENTS)),
        "mass_HHe": float(a[I_H] * w[I_H] + a[I_HE] * w[I_HE]),
        "mass_metals": float((a[2:] * w[2:]).sum()),
        "dust": SET_METALLICITY[name],
        "A_C": float(a[I_C]), "A_O": float(a[I_O]),
        "A_Si": float(a[I_SI]), "A_Fe": float(a[I_FE]),
    }


__all__ = ["ELEMENTS", "METALS", "ATOMIC_WEIGHT", "ABUNDANCE_SETS", "SET_METALLICITY",
           "SOLAR_Z_MASS", "LOW_IP_ELEMENTS", "abundances", "composition_constants",
           "check_set_name"]
