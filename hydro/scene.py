"""Scenes: TOML files that say what to simulate, checked against a fixed schema.

A scene has the sections

    [scene]          name, description
    [domain]         box (length, scalar or list), periodic (bool)
    [units]          system: "code" (kpc, Msun, km/s) or "none" (dimensionless)
    [ic]             kind (glass | sod | sedov), n (number of gas particles), seed, and the
                     kind's own keys (see IC_KEYS)
    [hydro]          estimator ("sph" | "dtfe") and its parameters, gamma, viscosity, step factors
    [effects.NAME]   one table per effect (hydro.effects.REGISTRY), with its parameters
    [run]            t_end, snapshot_every, seed, output, log_every, max_steps

Physical quantities are numbers in the scene's units or strings with a unit ("15 Myr",
"0.6 kpc", "0.3 cm^-3"), in the file and in ``--set section.key=value`` overrides alike. A
number density (cm^-3) given for a density means hydrogen nuclei, converted to mass density
with the abundance set of the cooling effect (solar by default). Unknown sections, keys and
effect names stop the scene before anything runs, with the list of valid names; the resolved
parameters (all defaults filled in) are what the run writes next to its outputs.
"""
from __future__ import annotations

import copy
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from . import units as U

SECTIONS = {
    "scene": {"name": ("str", "unnamed"), "description": ("str", "")},
    "domain": {"box": ("box", 1.0), "periodic": ("bool", True)},
    "units": {"system": ("str", "none")},
    "ic": {"kind": ("str", "glass"), "n": ("int", 4096), "seed": ("int", 0)},
    "hydro": {"estimator": ("str", "sph"), "n_neighbours": ("float", 50.0),
              "rho_floor": ("quantity:density", 0.0), "backend": ("str", "qhull"),
              "gamma": ("float", 5.0 / 3.0), "alpha": ("float", 0.5), "beta": ("float", 1.0),
              "eta": ("float", 0.1), "viscosity": ("bool", True), "courant": ("float", 0.3),
              "acc_factor": ("float", 0.25), "dt_min": ("quantity:time", 0.0)},
    "run": {"t_end": ("quantity:time", 1.0), "snapshot_every": ("quantity:time", None),
            "seed": ("int", 0), "output": ("str", "runs/{name}-{estimator}"),
            "log_every": ("int", 10), "max_steps": ("int", None)},
}

IC_KEYS = {
    "glass": {"density": ("quantity:density", 1.0), "temperature": ("quantity:temperature", None),
              "pressure": ("quantity:pressure", None), "glass_estimator": ("str", "sph")},
    "sod": {"length": ("quantity:length", 2.0), "width": ("quantity:length", 0.125),
            "rho_left": ("float", 1.0), "p_left": ("float", 1.0), "rho_right": ("float", 0.25),
            "p_right": ("float", 0.1795)},
    "sedov": {"energy": ("quantity:energy", 1.0), "density": ("quantity:density", 1.0),
              "n_inject": ("int", None), "u_background": ("quantity:specific_energy", 1e-6)},
}


def shipped_scenes() -> dict[str, Path]:
    """Name -> path of the scenes shipped in hydro/scenes/."""
    d = resources.files("hydro") / "scenes"
    return {p.name[:-5]: Path(str(p)) for p in d.iterdir() if p.name.endswith(".toml")}


def _parse_override(text: str):
    if "=" not in text:
        raise ValueError(f"--set expects section.key=value; got {text!r}")
    key, value = text.split("=", 1)
    try:
        v = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        v = value.strip()
    return key.strip().split("."), v


def load(scene, overrides=()) -> dict:
    """Read a scene (shipped name or path), apply ``section.key=value`` overrides, validate
    and resolve it. Returns the resolved parameter dict (plain TOML types)."""
    path = Path(scene)
    shipped = shipped_scenes()
    if not path.exists():
        if str(scene) not in shipped:
            raise ValueError(f"no scene {scene!r}: not a file and not a shipped scene; shipped "
                             f"scenes: {sorted(shipped)}")
        path = shipped[str(scene)]
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    raw = copy.deepcopy(raw)
    for text in overrides:
        keys, value = _parse_override(text)
        d = raw
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        d[keys[-1]] = value
    return resolve(raw, source=str(path))


def _check_keys(section, given: dict, allowed: dict):
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in [{section}]; valid keys: {sorted(allowed)}")


def resolve(raw: dict, source="<scene>") -> dict:
    """Validate a raw scene dict and fill in defaults (see module docstring)."""
    from .effects import REGISTRY
    allowed = set(SECTIONS) | {"effects"}
    unknown = sorted(set(raw) - allowed)
    if unknown:
        raise ValueError(f"unknown section(s) {unknown} in {source}; valid sections: "
                         f"{sorted(allowed)}")
    out = {}
    for sec, schema in SECTIONS.items():
        given = raw.get(sec, {})
        if not isinstance(given, dict):
            raise ValueError(f"[{sec}] must be a table")
        schema = dict(schema)
        if sec == "ic":
            kind = given.get("kind", schema["kind"][1])
            if kind not in IC_KEYS:
                raise ValueError(f"unknown initial condition kind {kind!r}; valid kinds: "
                                 f"{sorted(IC_KEYS)}")
            schema.update(IC_KEYS[kind])
        _check_keys(sec, given, schema)
        out[sec] = {k: given.get(k, default) for k, (_, default) in schema.items()}
    effects = raw.get("effects", {})
    out["effects"] = {}
    for name, params in effects.items():
        if name not in REGISTRY:
            raise ValueError(f"unknown effect {name!r} in {source}; valid effects: {sorted(REGISTRY)}")
        cls = REGISTRY[name]
        _check_keys(f"effects.{name}", params, cls.defaults)
        out["effects"][name] = {**cls.defaults, **params}
    if out["units"]["system"] not in U.SYSTEMS:
        raise ValueError(f"unknown unit system {out['units']['system']!r}; valid: {sorted(U.SYSTEMS)}")
    if out["hydro"]["estimator"] not in ("sph", "dtfe"):
        raise ValueError(f"unknown estimator {out['hydro']['estimator']!r}; valid names: ['dtfe', 'sph']")
    out["run"]["output"] = out["run"]["output"].format(name=out["scene"]["name"],
                                                      estimator=out["hydro"]["estimator"])
    # parse every quantity now so that errors appear before the run starts
    quantities(out)
    return out


def _q(value, kind, system, sec, key):
    if value is None:
        return None
    try:
        if kind == "box":
            vals = value if isinstance(value, list) else [value]
            return np.array([U.parse_quantity(v, "length", system) for v in vals])
        if kind.startswith("quantity:"):
            dim = kind.split(":", 1)[1]
            if dim == "density" and isinstance(value, str):
                try:
                    return U.parse_quantity(value, "density", system)
                except ValueError:
                    # a number density: hydrogen nuclei per cm^3 (NONE's length unit is 1 cm)
                    return ("n_H", U.parse_quantity(value, "number_density", U.NONE))
            return U.parse_quantity(value, dim, system)
        if kind == "int":
            if isinstance(value, bool) or int(value) != value:
                raise ValueError(f"expected an integer, got {value!r}")
            return int(value)
        if kind == "float":
            return float(value)
        if kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"expected true or false, got {value!r}")
            return value
        return value
    except ValueError as e:
        raise ValueError(f"[{sec}] {key}: {e}") from None


def quantities(resolved: dict) -> dict:
    """The resolved scene with every quantity converted to numbers in the scene's units.

    A density given as a number density comes back as ("n_H", value in cm^-3); see ``build``.
    """
    system = U.get_system(resolved["units"]["system"])
    out = {}
    for sec in SECTIONS:
        schema = dict(SECTIONS[sec])
        if sec == "ic":
            schema.update(IC_KEYS[resolved["ic"]["kind"]])
        out[sec] = {k: _q(resolved[sec][k], schema[k][0], system, sec, k) for k in schema}
    out["effects"] = copy.deepcopy(resolved["effects"])
    return out


def to_toml(resolved: dict) -> str:
    """The resolved parameters as TOML text (for the run folder)."""
    def val(v):
        if v is None:
            return None
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'
    lines = []
    for sec, d in resolved.items():
        if sec == "effects":
            for name, p in d.items():
                lines.append(f"\n[effects.{name}]")
                lines += [f"{k} = {val(v)}" for k, v in p.items() if v is not None]
            continue
        lines.append(f"\n[{sec}]")
        lines += [f"{k} = {val(v)}" for k, v in d.items() if v is not None]
    return "\n".join(lines).lstrip() + "\n"


# ------------------------------------------------------------------ building a simulation
def thermal_model(q):
    """The scene's ThermalModel (its cooling effect's; solar model D without one): the one
    thermal model the dynamics, n_H-T conversions and analyses all use."""
    from .ism import ThermalModel
    c = q["effects"].get("cooling")
    if c and c.get("model", "D") != "none":
        return ThermalModel(**{k: v for k, v in c.items() if k != "timestep_fraction"})
    return ThermalModel("D")


def _density(q, system):
    """Mass density in code units from the scene value (mass density or ("n_H", cm^-3))."""
    d = q["ic"]["density"]
    if isinstance(d, tuple):
        if system.name == "none":
            raise ValueError("[ic] density is a number density (cm^-3) but [units] system is "
                             "'none': give a dimensionless density or use system = 'code'")
        rho_cgs = float(thermal_model(q).mass_density(d[1]))
        return system.from_cgs(rho_cgs, "density"), d[1]
    return d, None


def build(resolved: dict):
    """A ready-to-run hydro.Simulation for a resolved scene."""
    from . import ic as IC
    from .effects import make_effect
    from .forces import Viscosity
    from .particles import Particles
    from .simulation import Simulation
    from .thermo import entropy_from_pressure, entropy_from_energy
    q = quantities(resolved)
    system = U.get_system(q["units"]["system"])
    h = q["hydro"]
    box = q["domain"]["box"]
    box = np.broadcast_to(box, (3,)).copy() if box.size == 1 else box
    icq = q["ic"]
    kind = icq["kind"]
    gamma = h["gamma"]
    if kind == "glass":
        x = IC.glass(icq["n"], box, seed=icq["seed"], estimator=icq["glass_estimator"])
        rho, n_H = _density(q, system)
        mass = rho * np.prod(box) / icq["n"]
        if icq["temperature"] is not None:
            if system.name == "none":
                raise ValueError("[ic] temperature needs physical units ([units] system = 'code');"
                                 " give a dimensionless pressure instead")
            c = q["effects"].get("cooling")
            if c and c.get("model", "D") != "none":
                # mu follows the cooling model's ionization balance at (n_H, T)
                model = thermal_model(q)
                nh = n_H if n_H is not None else float(
                    model.hydrogen_density(system.to_cgs(rho, "density")))
                u_cgs = float(model.specific_energy(nh, icq["temperature"]))
            else:
                # no thermal physics in the scene: neutral atomic gas of the solar set
                from .ism.abundances import composition_constants
                k = composition_constants("solar")
                mu = (k["mass_HHe"] + k["mass_metals"]) / (1 + k["y_He"] + k["metals"])
                u_cgs = float(U.temperature_to_specific_energy(icq["temperature"], mu))
            A = entropy_from_energy(system.from_cgs(u_cgs, "specific_energy"), rho, gamma)
        elif icq["pressure"] is not None:
            A = entropy_from_pressure(icq["pressure"], rho, gamma)
        else:
            raise ValueError("[ic] kind = 'glass' needs a temperature or a pressure")
        particles = Particles(x, 0.0, mass, A)
    elif kind == "sod":
        ncubes = int(round(icq["length"] / icq["width"]))
        n_left = int(round(icq["n"] / (ncubes / 2 * (1 + icq["rho_right"] / icq["rho_left"]))))
        particles, box = IC.sod_tube(n_left, icq["length"], icq["width"], gamma, icq["seed"],
                                     (icq["rho_left"], 0.0, icq["p_left"]),
                                     (icq["rho_right"], 0.0, icq["p_right"]))
    elif kind == "sedov":
        n_inject = icq["n_inject"] or (1 if h["estimator"] == "sph" else 8)
        particles, box = IC.sedov_blast(icq["n"], icq["energy"], icq["density"], box, gamma,
                                        icq["seed"], icq["u_background"], n_inject)
    else:  # pragma: no cover - resolve() refuses unknown kinds
        raise ValueError(kind)
    est_params = ({"n_neighbours": h["n_neighbours"], "rho_floor": h["rho_floor"]}
                  if h["estimator"] == "sph" else {"backend": h["backend"]})
    visc = Viscosity(h["alpha"], h["beta"], h["eta"]) if h["viscosity"] else None
    effects = [make_effect(name, p) for name, p in q["effects"].items()]
    sim = Simulation(particles, h["estimator"], box=box if q["domain"]["periodic"] else None,
                     gamma=gamma, viscosity=visc, effects=effects, units=system,
                     courant=h["courant"], acc_factor=h["acc_factor"], dt_min=h["dt_min"],
                     seed=q["run"]["seed"], estimator_params=est_params)
    return sim, q
