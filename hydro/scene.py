"""Scenes: TOML files that say what to simulate, checked against a fixed schema.

A scene has the sections

    [scene]          name, description
    [domain]         box (length: scalar, list of 3, or list of 2 for 2D), periodic (bool)
    [units]          system: "code" (kpc, Msun, km/s) or "none" (dimensionless)
    [ic]             kind (glass | sod | sedov | evrard | uniform-sphere | plummer | galaxy |
                     kelvin-helmholtz), n (number of particles),
                     seed, and the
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
import os
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np

from . import units as U
from .schema import InputError, Key, check_names, choice, non_negative, positive, show

_n = "(the seed's N_nb of eq. 2.6; > 32/3, the particle's own term)"
SECTIONS = {
    "scene": {"name": Key("str", "unnamed", "name of the scene (used in run.output)"),
              "description": Key("text", "", "one line shown by 'hydro scenes'")},
    "domain": {"box": positive("domain", 1.0, "side length(s) of the box [length]"),
               "periodic": Key("bool", True, "periodic box (false: open domain)")},
    "units": {"system": choice(sorted(U.SYSTEMS), "none",
                               "'code' = kpc, Msun, km/s; 'none' = dimensionless")},
    "ic": {"kind": Key("choice", "glass", "initial condition",
                       choices=("glass", "sedov", "sod", "evrard", "uniform-sphere",
                                "plummer", "galaxy", "kelvin-helmholtz")),
           "n": Key("int", 4096, "number of gas particles", lo=4),
           "seed": non_negative("int", 0, "random seed of the initial condition")},
    "hydro": {"estimator": choice(("sph", "dtfe"), "sph", "density estimator"),
              "n_neighbours": Key("float", 50.0, f"SPH neighbour number {_n}", lo=32 / 3,
                                  lo_open=True),
              "rho_floor": non_negative("quantity:density", 0.0,
                                        "SPH density floor rho_tilde of eq. 2.6 [density]"),
              "sph_mass_form": choice(("own", "mean"), "mean",
                                      "SPH h constraint's mass: 'own' = each support holds "
                                      "n_neighbours of the particle's own mass (local; right "
                                      "where masses differ region by region); 'mean' = the "
                                      "mean mass, the seed's eq. 2.6 (settles better in fine "
                                      "mixtures of masses); the same for equal masses"),
              "backend": choice(("qhull", "tetgen", "cgal"), "qhull", "DTFE tessellation backend"),
              "gamma": Key("float", 5.0 / 3.0, "adiabatic index", lo=1.0, lo_open=True),
              "alpha": non_negative("float", 0.5, "artificial viscosity alpha (eq. 3.4)"),
              "beta": non_negative("float", 1.0, "artificial viscosity beta (eq. 3.4)"),
              "eta": positive("float", 0.1, "viscosity softening eta (eq. 3.4)"),
              "viscosity": Key("bool", True, "artificial viscosity on"),
              "balsara": Key("bool", False, "Balsara (1995) shear switch on the viscosity "
                             "(hydro.forces)"),
              "courant": Key("float", 0.3, "Courant factor C_cfl", lo=0.0, lo_open=True, hi=1.0),
              "acc_factor": positive("float", 0.25, "acceleration step factor C_acc"),
              "dt_min": non_negative("quantity:time", 0.0,
                                     "smallest allowed step: a run stops below it [time]")},
    "run": {"t_end": positive("quantity:time", 1.0, "end time [time]"),
            "snapshot_every": positive("quantity:time", None, "snapshot interval [time]",
                                       optional=True),
            "seed": non_negative("int", 0, "seed of the run's random generator"),
            "output": Key("str", "runs/{name}-{estimator}", "output folder ({name}, "
                          "{estimator}, {feedback}: the feedback method, are filled in)"),
            "log_every": Key("int", 10, "steps between progress lines", lo=1),
            "max_steps": Key("int", None, "stop (with a snapshot) after this many steps",
                             lo=1, optional=True),
            "timestepping": choice(("global", "block"), "global",
                                   "one adaptive step for all, or individual power-of-two steps"),
            "dt_max": positive("quantity:time", None, "longest step; block steps: the top "
                               "level (default snapshot_every, else t_end), which must divide "
                               "t_end and snapshot_every", optional=True),
            "max_level": Key("int", 30, "block steps: levels below dt_max (the shortest step "
                             "is dt_max / 2^max_level)", lo=1, hi=52),
            "limiter": Key("float", 4.0, "block steps: largest step ratio between neighbours "
                           "(Saitoh & Makino 2009); 'off' disables it", lo=2.0,
                           choices=("off",))},
}

#: written by ``hydro run`` into params.toml (the run's identity); ignored when read as a scene
RUN_INFO = "run_info"

IC_KEYS = {
    "glass": {"density": positive("quantity:density", 1.0,
                                  "mass density, or a number density of H nuclei ('0.3 cm^-3')"),
              "temperature": positive("quantity:temperature", None, "temperature [K]",
                                      optional=True),
              "pressure": positive("quantity:pressure", None, "pressure (instead of a "
                                   "temperature)", optional=True),
              "glass_estimator": choice(("sph", "dtfe"), "sph", "density the glass is relaxed with"),
              "arrangement": choice(("glass", "bcc"), "glass", "the particles: a relaxed glass, "
                                    "or a BCC lattice (2 k^3 per cubic copy of the box; "
                                    "exactly uniform and stable to DTFE)"),
              "stars": Key("int", 0, "star particles at the box centre (e.g. one supernova "
                           "source for the feedback tests)", lo=0),
              "star_mass": positive("quantity:mass", None, "mass of each star (default the gas "
                                    "particle mass) [mass]", optional=True),
              "star_radius": Key("quantity:length", 0.0, "stars uniform in a sphere of this "
                                 "radius about the centre (0: all at the centre) [length]",
                                 lo=0.0),
              "star_age": Key("quantity:time", 0.0, "age of the stars at t = 0 [time]", lo=0.0)},
    "sod": {"length": positive("quantity:length", 2.0, "tube length [length]"),
            "width": positive("quantity:length", 0.125, "tube width [length]"),
            "rho_left": positive("float", 1.0, "left density"),
            "p_left": positive("float", 1.0, "left pressure"),
            "rho_right": positive("float", 0.25, "right density"),
            "p_right": positive("float", 0.1795, "right pressure"),
            "arrangement": choice(("glass", "bcc"), "glass", "particles in each cube: an SPH "
                                  "glass, or a BCC lattice (uniform to DTFE; masses then set "
                                  "per side)")},
    "evrard": {"mass": positive("quantity:mass", 1.0, "sphere mass [mass]"),
               "radius": positive("quantity:length", 1.0, "sphere radius [length]"),
               "u_factor": positive("float", 0.05, "specific energy u = u_factor G M / R "
                                    "(Evrard 1988: 0.05)")},
    "uniform-sphere": {
        "mass": positive("quantity:mass", 1.0, "sphere mass [mass]"),
        "radius": positive("quantity:length", 1.0, "sphere radius [length]"),
        "temperature": positive("quantity:temperature", None, "temperature [K] (mu from the "
                                "cooling model's ionization balance at the mean density)",
                                optional=True),
        "u": positive("quantity:specific_energy", None, "specific internal energy (instead "
                      "of a temperature)", optional=True),
        "turbulence": non_negative("float", 0.0, "turbulent kinetic energy / |W| (|W| = 3 G "
                                   "M^2 / (5 R)): solenoidal Gaussian field, P(k) ~ k^-4; "
                                   "0: at rest")},
    "plummer": {"mass": positive("quantity:mass", 1.0, "total mass [mass]"),
                "a": positive("quantity:length", 1.0, "Plummer scale length [length]"),
                "r_max": positive("quantity:length", None, "truncation radius (default 20 a)",
                                  optional=True),
                "particle_kind": choice(("dark", "star"), "dark", "kind of the particles")},
    "galaxy": {   # hydro.ic.galaxy (seed ch. 2.6, 3.5, 4, 5); n = gas particles (0: none)
        "n_star": Key("int", 20000, "number of star particles of the initial disk", lo=1),
        "star_mass": positive("quantity:mass", 1.5e8, "stellar disk mass (kept exactly; "
                              "Sigma_0 = M / (2 pi R_d^2 f(R_max/R_d)), eq. 4.2) [mass]"),
        "star_scale_length": positive("quantity:length", 0.5, "stellar scale length R_d "
                                      "[length]"),
        "star_scale_height": positive("quantity:length", 0.2, "stellar sech^2 scale height "
                                      "h_z [length]"),
        "star_r_max": positive("quantity:length", None, "stellar disk truncation (default "
                               "5 R_d) [length]", optional=True),
        "toomre_q": positive("float", 1.5, "Toomre Q = sigma_R kappa / (3.36 G Sigma_*) of "
                             "the stars at q_radius (sigma_R^2 ~ Sigma_*)"),
        "q_radius": positive("quantity:length", None, "radius where Q is set (default "
                             "2.4 R_d) [length]", optional=True),
        "star_velocities": choice(("df", "moments"), "df", "stellar disk: orbits from a "
                                  "Shu-type distribution function (stationary) or Gaussian "
                                  "velocities with Jeans moments (Hernquist 1993)"),
        "star_ages": choice(("uniform", "exponential"), "uniform", "initial stellar ages: "
                            "uniform over star_age_max (ch. 3; the dwarfs) or SFR ~ "
                            "exp(-t/star_sfr_timescale) over star_age_max (ch. 2)"),
        "star_age_max": positive("quantity:time", "12 Gyr", "age of the oldest initial "
                                 "stars [time]"),
        "star_sfr_timescale": positive("quantity:time", "5.2 Gyr", "e-folding time of the "
                                       "'exponential' ages (ch. 2: 5.2 Gyr) [time]"),
        "gas_mass": positive("quantity:mass", 2e8, "gas disk mass (kept exactly: Sigma_g "
                             "follows) [mass]"),
        "gas_scale_length": positive("quantity:length", 0.75, "R_g of Sigma_g/(1 + R/R_g) "
                                     "(eq. 4.1) [length]"),
        "gas_r_trunc": positive("quantity:length", 6.0, "gas truncation radius, or R_t of the "
                                "taper (eq. 5.5) [length]"),
        "gas_taper_width": non_negative("quantity:length", 0.0, "dR_t of the Fermi taper "
                                        "(eq. 5.5; 0: a sharp truncation) [length]"),
        "gas_height_centre": positive("quantity:length", 0.1, "initial gas thickness at R = 0 "
                                      "(ch. 4: 100 pc) [length]"),
        "gas_height_outer": positive("quantity:length", 1.0, "initial gas thickness at "
                                     "gas_height_radius (ch. 4: 1 kpc) [length]"),
        "gas_height_radius": positive("quantity:length", 6.0, "radius of gas_height_outer "
                                      "(ch. 4: 6 kpc; quadratic in R between) [length]"),
        "gas_dispersion": non_negative("quantity:velocity", 0.0, "isotropic gas velocity "
                                       "dispersion (ch. 5: >= 10 km/s) [velocity]"),
        "gas_temperature": positive("quantity:temperature", 1e4, "gas temperature at t = 0 "
                                    "[K]"),
        "settle_time": non_negative("quantity:time", "200 Myr", "isothermal settling of the "
                                    "gas before t = 0 (ch. 4; 0: none) [time]"),
        "settle_temperature": positive("quantity:temperature", 1e4, "temperature of the "
                                       "settling (ch. 4: 1e4 K) [K]"),
        "settle_dt_max": positive("quantity:time", "1 Myr", "top block step of the settling "
                                  "[time]")},
    "kelvin-helmholtz": {   # McNally, Lyra & Passy (2012); hydro.analytic.kelvin_helmholtz
        "rho_1": positive("float", 1.0, "density of the outer (light) stream"),
        "rho_2": positive("float", 2.0, "density of the middle (dense) stream"),
        "u_1": Key("float", 0.5, "v_x of the outer stream"),
        "u_2": Key("float", -0.5, "v_x of the middle stream"),
        "smoothing": positive("float", 0.025, "smoothing length L of the layers"),
        "pressure": positive("float", 2.5, "uniform pressure"),
        "amplitude": non_negative("float", 0.01, "seed v_y = amplitude sin(4 pi x)")},
    "sedov": {"energy": positive("quantity:energy", 1.0, "blast energy [energy]"),
              "density": positive("quantity:density", 1.0, "background density"),
              "n_inject": Key("int", None, "particles that receive the energy (default 1 for "
                              "SPH, 8 for DTFE)", lo=1, optional=True),
              "u_background": positive("quantity:specific_energy", 1e-6,
                                       "background specific energy")},
}


def shipped_scenes() -> dict[str, Path]:
    """Name -> path of the scenes shipped in hydro/scenes/."""
    d = resources.files("hydro") / "scenes"
    return {p.name[:-5]: Path(str(p)) for p in d.iterdir() if p.name.endswith(".toml")}


def _parse_override(text: str):
    if "=" not in text or not text.split("=", 1)[0].strip():
        raise InputError(f"--set {text!r}: expected section.key=value, e.g. --set ic.n=2000")
    key, value = text.split("=", 1)
    try:
        v = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        v = value.strip()
    keys = [k.strip() for k in key.strip().split(".")]
    if len(keys) < 2 or not all(keys):
        raise InputError(f"--set {text!r}: expected section.key=value (e.g. run.t_end='5 Myr' "
                         "or effects.cooling.G0=10)")
    return keys, v


def scene_path(scene) -> Path:
    """The TOML file of a scene argument: a path if it ends in .toml or contains a path
    separator, else a shipped scene's name."""
    text = str(scene)
    shipped = shipped_scenes()
    if text.endswith(".toml") or "/" in text or (os.sep in text):
        path = Path(text)
        if not path.is_file():
            hint = f" (did you mean the shipped scene {path.stem!r}?)" if path.stem in shipped else ""
            raise InputError(f"no scene file {text!r}{hint}; shipped scenes: "
                             f"{', '.join(sorted(shipped))}")
        return path
    if text not in shipped:
        local = " (for a file here, write ./" + text + ")" if Path(text).is_file() else ""
        raise InputError(f"no shipped scene {text!r}{local}; shipped scenes: "
                         f"{', '.join(sorted(shipped))} (or give a path to a .toml file)")
    if Path(text).is_file():
        raise InputError(f"{text!r} is both a shipped scene and a file in this folder: write "
                         f"./{text} for the file, or rename it")
    return shipped[text]


def load(scene, overrides=()) -> dict:
    """Read a scene (shipped name or path), apply ``section.key=value`` overrides, validate
    and resolve it. Returns the resolved parameter dict (plain TOML types)."""
    path = scene_path(scene)
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML: {e}; fix the file's syntax") from None
    except OSError as e:
        raise InputError(f"cannot read scene {path}: {e.strerror}") from None
    raw = copy.deepcopy(raw)
    raw.pop(RUN_INFO, None)
    set_keys = set()
    for text in overrides:
        keys, value = _parse_override(text)
        d = raw
        for k in keys[:-1]:
            if not isinstance(d.setdefault(k, {}), dict):
                raise InputError(f"--set {text}: {'.'.join(keys[:keys.index(k) + 1])} is a value,"
                                 " not a table")
            d = d[k]
        d[keys[-1]] = value
        set_keys.add(tuple(keys))
    return resolve(raw, source=str(path), overridden=set_keys)


def _where(source, overridden, *keys):
    if tuple(keys) in overridden:
        return "--set " + ".".join(keys)
    sec, key = ".".join(keys[:-1]), keys[-1]
    return f"{source}: [{sec}] {key}"


def _names_where(source, overridden, *table):
    """Source text for an unknown name in ``table``: the --set that brought it, or the file."""
    def where(name):
        for keys in overridden:
            if keys[:len(table) + 1] == (*table, name):
                return "--set " + ".".join(keys)
        return f"{source}: [{'.'.join(table)}]" if table else source
    return where


def _table(value, source, overridden, *keys):
    if not isinstance(value, dict):
        where = _where(source, overridden, *keys)
        raise InputError(f"{where} = {show(value)}: [{'.'.join(keys)}] must be a table of keys, "
                         f"e.g. --set {'.'.join(keys)}.KEY=VALUE")
    return value


def section_schema(sec: str, kind: str | None = None) -> dict:
    """The keys of a scene section; [ic] adds the keys of its kind."""
    schema = dict(SECTIONS[sec])
    if sec == "ic":
        schema.update(IC_KEYS[kind or "glass"])
    return schema


def resolve(raw: dict, source="<scene>", overridden=frozenset()) -> dict:
    """Validate a raw scene dict and fill in defaults (see module docstring).

    Every key is checked against the schema (type, sign, range, finiteness, unit) and the
    keys are checked against each other; any problem raises InputError before anything is
    built.
    """
    from .effects import REGISTRY
    raw = {k: v for k, v in raw.items() if k != RUN_INFO}
    check_names(raw, set(SECTIONS) | {"effects"}, "section", _names_where(source, overridden))
    system_name = _table(raw.get("units", {}), source, overridden, "units").get("system", "none")
    SECTIONS["units"]["system"].check(system_name, U.NONE, _where(source, overridden, "units",
                                                                    "system"))
    system = U.get_system(system_name)
    out = {}
    for sec in SECTIONS:
        given = _table(raw.get(sec, {}), source, overridden, sec)
        kind = None
        if sec == "ic":
            kind = given.get("kind", "glass")
            SECTIONS["ic"]["kind"].check(kind, system, _where(source, overridden, "ic", "kind"))
        schema = section_schema(sec, kind)
        check_names(given, schema, "key", _names_where(source, overridden, sec))
        out[sec] = {}
        for k, key in schema.items():
            v = given.get(k, key.default)
            key.check(v, system, _where(source, overridden, sec, k))
            out[sec][k] = v
    effects = _table(raw.get("effects", {}), source, overridden, "effects")
    check_names(effects, REGISTRY, "effect", _names_where(source, overridden, "effects"))
    out["effects"] = {}
    for name, params in effects.items():
        _table(params, source, overridden, "effects", name)
        schema = REGISTRY[name].schema
        check_names(params, schema, "key", _names_where(source, overridden, "effects", name))
        out["effects"][name] = {}
        for k, key in schema.items():
            v = params.get(k, key.default)
            key.check(v, system, _where(source, overridden, "effects", name, k))
            out["effects"][name][k] = v
    fb = out["effects"].get("feedback", {}).get("method", "none")
    try:
        out["run"]["output"] = out["run"]["output"].format(
            name=out["scene"]["name"], estimator=out["hydro"]["estimator"], feedback=fb)
    except (KeyError, IndexError, ValueError) as e:
        raise InputError(f"{_where(source, overridden, 'run', 'output')} = "
                         f"{show(out['run']['output'])}: unknown placeholder {e}; use {{name}}, "
                         "{estimator} or {feedback}") from None
    _check_together(out, source, overridden)
    return out


def _check_together(r: dict, source, overridden) -> None:
    """Checks between keys (each key alone has passed its own)."""
    from .effects import REGISTRY
    w = lambda *k: _where(source, overridden, *k)      # noqa: E731
    q = quantities(r)
    ic, hyd = q["ic"], q["hydro"]
    box = np.asarray(q["domain"]["box"], float)
    if ic["kind"] in ("glass", "sedov"):
        reps = box / box.min()
        if not np.allclose(reps, np.rint(reps), rtol=1e-9):
            raise InputError(f"{w('domain', 'box')} = {show(r['domain']['box'])}: a glass box "
                             "needs sides that are integer multiples of the shortest side")
        copies = int(np.prod(np.rint(reps)))
        if ic["kind"] == "glass" and ic["arrangement"] == "bcc" and \
                bcc_side(ic["n"], copies) is None:
            lo = int((ic["n"] / copies / 2) ** (1 / 3))
            raise InputError(f"{w('ic', 'n')} = {ic['n']}: a BCC lattice holds 2 k^3 "
                             f"particles per cubic copy ({copies} here); use e.g. "
                             f"{2 * max(lo, 1)**3 * copies} or {2 * (lo + 1)**3 * copies}")
        if ic["n"] % copies:
            raise InputError(f"{w('ic', 'n')} = {ic['n']}: not divisible by the {copies} cubic "
                             f"glass copies of the box {show(r['domain']['box'])}; use a multiple")
    if ic["kind"] == "sod":
        ratio = ic["length"] / ic["width"]
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) % 2 or round(ratio) < 2:
            raise InputError(f"{w('ic', 'length')} = {show(r['ic']['length'])}: the tube length "
                             f"must be an even multiple of the width {show(r['ic']['width'])}")
    if box.size == 2 and ic["kind"] != "kelvin-helmholtz":
        raise InputError(f"{w('domain', 'box')} = {show(r['domain']['box'])}: a 2D box is for "
                         f"the kelvin-helmholtz test only; give one length or a list of 3")
    if ic["kind"] == "kelvin-helmholtz" and (box.size != 2 or not np.allclose(box, 1.0) or
                                             not q["domain"]["periodic"]):
        raise InputError(f"{w('domain', 'box')} = {show(r['domain']['box'])}: the "
                         "Kelvin-Helmholtz test is 2D in the periodic unit square; set "
                         "domain.box = [1.0, 1.0] and domain.periodic = true")
    if ic["kind"] in ("evrard", "uniform-sphere", "plummer") and q["domain"]["periodic"]:
        raise InputError(f"{w('domain', 'periodic')} = true: an isolated "
                         f"{ic['kind'].removesuffix('-sphere')} sphere needs an open domain; "
                         "set domain.periodic = false")
    if ic["kind"] == "plummer" and "gravity" in r["effects"] and \
            r["effects"]["gravity"].get(f"softening_{ic['particle_kind']}") is None:
        raise InputError(f"{w('ic', 'particle_kind')} = {show(ic['particle_kind'])}: set "
                         f"effects.gravity.softening_{ic['particle_kind']} for these particles")
    if ic["kind"] == "sedov" and ic["n_inject"] is not None and ic["n_inject"] > ic["n"]:
        raise InputError(f"{w('ic', 'n_inject')} = {ic['n_inject']}: more than the "
                         f"{ic['n']} particles; choose n_inject <= ic.n")
    if ic["kind"] == "galaxy":
        _check_galaxy(r, q, w, source)
    elif hyd["estimator"] == "sph" and hyd["n_neighbours"] >= ic["n"]:
        raise InputError(f"{w('hydro', 'n_neighbours')} = {show(r['hydro']['n_neighbours'])}: "
                         f"not fewer than the {ic['n']} particles; lower it or raise ic.n")
    if hyd["estimator"] == "dtfe":
        from dtfe.backends import missing_package
        pkg = missing_package(hyd["backend"])
        if pkg is not None:
            raise InputError(f"{w('hydro', 'backend')} = {show(r['hydro']['backend'])}: the "
                             f"package {pkg} is not installed; pip install -e '.[{hyd['backend']}]'"
                             " or use backend = 'qhull'")
    if hyd["dt_min"] >= q["run"]["t_end"]:
        raise InputError(f"{w('hydro', 'dt_min')} = {show(r['hydro']['dt_min'])}: not below "
                         f"run.t_end = {show(r['run']['t_end'])}; lower dt_min")
    run = q["run"]
    if run["timestepping"] == "block" and hyd["balsara"] and hyd["viscosity"]:
        raise InputError(f"{w('hydro', 'balsara')} = true: the shear switch needs every "
                         "particle's full set of viscosity pairs, which block substeps do not "
                         "build; use run.timestepping = 'global' or hydro.balsara = false")
    if run["timestepping"] == "block":
        dt_max = block_dt_max(q)
        for k in ("t_end", "snapshot_every"):
            if run[k] is not None:
                ratio = run[k] / dt_max
                if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
                    raise InputError(f"{w('run', 'dt_max')} = {show(r['run']['dt_max'])}: "
                                     f"block steps end together every dt_max, so it must "
                                     f"divide run.{k} = {show(r['run'][k])}; choose "
                                     f"run.{k} / 2^k")
    physical = r["units"]["system"] != "none"
    if ic["kind"] == "uniform-sphere":
        if (ic["temperature"] is None) == (ic["u"] is None):
            raise InputError(f"{source}: [ic] kind = 'uniform-sphere' needs exactly one of "
                             "temperature and u; " + ("set one of them" if ic["u"] is None
                                                      else "keep one"))
        if ic["temperature"] is not None and not physical:
            raise InputError(f"{w('ic', 'temperature')} = {show(r['ic']['temperature'])}: a "
                             "temperature needs physical units ([units] system = 'code'); give "
                             "a specific energy u instead")
    if ic["kind"] == "glass":
        if ic["temperature"] is None and ic["pressure"] is None:
            raise InputError(f"{source}: [ic] kind = 'glass' needs a temperature or a pressure;"
                             " set one of them")
        if ic["temperature"] is not None and ic["pressure"] is not None:
            raise InputError(f"{source}: [ic] gives both a temperature and a pressure; keep one")
        if ic["temperature"] is not None and not physical:
            raise InputError(f"{w('ic', 'temperature')} = {show(r['ic']['temperature'])}: a "
                             "temperature needs physical units ([units] system = 'code'); give "
                             "a dimensionless pressure instead")
    for k in ("density", "rho_floor"):
        sec = "ic" if k == "density" else "hydro"
        val = q[sec].get(k)
        if isinstance(val, tuple) and not physical:
            raise InputError(f"{w(sec, k)} = {show(r[sec][k])}: a number density needs "
                             "physical units ([units] system = 'code'); give a dimensionless "
                             "density")
    for name, params in r["effects"].items():
        REGISTRY[name].check_scene(params, r, lambda k, n=name: w("effects", n, k))


def _check_galaxy(r, q, w, source) -> None:
    """Checks of a galaxy scene (hydro.ic.galaxy) between its keys and effects."""
    ic, eff = q["ic"], r["effects"]
    if r["units"]["system"] != "code":
        raise InputError(f"{w('units', 'system')} = {show(r['units']['system'])}: a galaxy "
                         "needs physical units; set [units] system = 'code' (kpc, Msun, km/s)")
    if q["domain"]["periodic"]:
        raise InputError(f"{w('domain', 'periodic')} = true: a galaxy needs an open domain; "
                         "set domain.periodic = false")
    if "halo" not in eff:
        raise InputError(f"{source}: [ic] kind = 'galaxy' needs a static halo; add "
                         "[effects.halo] (e.g. profile = 'cored-gaussian')")
    if "gravity" not in eff or eff["gravity"].get("softening_star") is None:
        raise InputError(f"{source}: [ic] kind = 'galaxy' needs self-gravity with a star "
                         "softening; add [effects.gravity] softening_star = '30 pc'")
    if r["hydro"]["estimator"] != "sph" and ic["n"] > 0 and ic["settle_time"] > 0:
        raise InputError(f"{w('ic', 'settle_time')} = {show(r['ic']['settle_time'])}: the "
                         "settling runs with SPH; set hydro.estimator = 'sph' or settle_time = 0")
    if 0 < ic["n"] <= q["hydro"]["n_neighbours"]:
        raise InputError(f"{w('hydro', 'n_neighbours')} = {show(r['hydro']['n_neighbours'])}: "
                         f"not fewer than the {ic['n']} gas particles; lower it or raise ic.n")
    rd = ic["star_scale_length"]
    rmax = ic["star_r_max"] if ic["star_r_max"] is not None else 5 * rd
    if rmax <= rd:
        raise InputError(f"{w('ic', 'star_r_max')} = {show(r['ic']['star_r_max'])}: the "
                         "stellar disk must extend beyond its scale length; raise it")
    if ic["gas_taper_width"] >= ic["gas_r_trunc"]:
        raise InputError(f"{w('ic', 'gas_taper_width')} = {show(r['ic']['gas_taper_width'])}:"
                         f" not below gas_r_trunc = {show(r['ic']['gas_r_trunc'])}; a taper "
                         "much narrower than the disk is meant (ch. 5: 0.25 kpc at 3-6 kpc)")
    if ic["star_ages"] == "uniform" and r["ic"]["star_sfr_timescale"] != \
            IC_KEYS["galaxy"]["star_sfr_timescale"].default:
        raise InputError(f"{w('ic', 'star_sfr_timescale')} = "
                         f"{show(r['ic']['star_sfr_timescale'])} has no meaning with star_ages "
                         "= 'uniform'; remove it or set star_ages = 'exponential'")
    if ic["settle_time"] > 0:
        k = ic["settle_time"] / ic["settle_dt_max"]
        if abs(k - round(k)) > 1e-9 * max(k, 1.0) or round(k) < 1:
            raise InputError(f"{w('ic', 'settle_dt_max')} = {show(r['ic']['settle_dt_max'])}: "
                             f"must divide settle_time = {show(r['ic']['settle_time'])}; "
                             "choose settle_time / 2^k")
    for name in ("star_formation", "feedback"):
        if name in eff and "isothermal" in eff:
            raise InputError(f"{source}: [effects.isothermal] with [effects.{name}]: the "
                             "isothermal effect is for the settling; remove one")


def block_dt_max(q) -> float:
    """The top step of block time steps: run.dt_max, else snapshot_every, else t_end."""
    run = q["run"]
    return next(v for v in (run["dt_max"], run["snapshot_every"], run["t_end"]) if v is not None)


def quantities(resolved: dict) -> dict:
    """The resolved scene with every quantity converted to numbers in the scene's units.

    A density given as a number density comes back as ("n_H", value in cm^-3); see ``build``.
    """
    from .effects import REGISTRY
    system = U.get_system(resolved["units"]["system"])
    out = {}
    for sec in SECTIONS:
        schema = section_schema(sec, resolved["ic"]["kind"])
        out[sec] = {k: key.check(resolved[sec][k], system, f"[{sec}] {k}")
                    for k, key in schema.items()}
    box = np.asarray(out["domain"]["box"], dtype=float)
    out["domain"]["box"] = box
    out["effects"] = {name: {k: REGISTRY[name].schema[k].check(v, system, f"[effects.{name}] {k}")
                             for k, v in p.items()}
                      for name, p in resolved["effects"].items()}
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


def _mass_density(value, q, system):
    """Mass density in code units from a scene value (mass density or ("n_H", cm^-3));
    returns (rho, n_H or None)."""
    if isinstance(value, tuple):
        rho_cgs = float(thermal_model(q).mass_density(value[1]))
        return system.from_cgs(rho_cgs, "density"), value[1]
    return value, None


def _specific_energy(T, rho, n_H, q, system) -> float:
    """Specific energy [code units] of gas at temperature T [K] and mass density rho [code
    units] (n_H [cm^-3] if known): mu from the cooling model's ionization balance at
    (n_H, T) where the scene has one, else neutral atomic gas of the solar set."""
    c = q["effects"].get("cooling")
    if c and c.get("model", "D") != "none":
        model = thermal_model(q)
        nh = n_H if n_H is not None else float(
            model.hydrogen_density(system.to_cgs(rho, "density")))
        u_cgs = float(model.specific_energy(nh, T))
    else:
        from .ism.abundances import composition_constants
        k = composition_constants("solar")
        mu = (k["mass_HHe"] + k["mass_metals"]) / (1 + k["y_He"] + k["metals"])
        u_cgs = float(U.temperature_to_specific_energy(T, mu))
    return system.from_cgs(u_cgs, "specific_energy")


GALAXY_IC_KEYS = {"n": "n_gas", "seed": "seed"}


def _galaxy(q, system):
    """(Particles, u_initial) of a galaxy scene: hydro.ic.galaxy.build in the scene's halo,
    with its gravity and SPH settings for the settling. The gas starts at gas_temperature with
    mu from the cooling model's ionisation balance at each particle's density (solar neutral
    gas without one). (The initial stars' supernova energy released before t = 0 counts as
    given: hydro.effects.feedback.)"""
    from .ic import galaxy as GAL
    icq = q["ic"]
    params = {GALAXY_IC_KEYS.get(k, k): v for k, v in icq.items()
              if k in IC_KEYS["galaxy"] or k in GALAXY_IC_KEYS}
    hyd = {k: q["hydro"][k] for k in GAL.SETTLE_HYDRO}
    particles, info = GAL.build(params, q["effects"]["halo"], q["effects"]["gravity"], hyd,
                                verbose=True)     # the settling's progress on stderr
    ng = particles.n_gas
    u0 = None
    if ng:
        T = icq["gas_temperature"]
        c = q["effects"].get("cooling")
        if c and c.get("model", "D") != "none":
            model = thermal_model(q)
            n_H = model.hydrogen_density(system.to_cgs(info["rho_gas"], "density"))
            u0 = system.from_cgs(np.asarray(model.specific_energy(n_H, T), float),
                                 "specific_energy")
        else:
            u0 = np.full(ng, _specific_energy(T, 1.0, 1.0, {"effects": {}}, system))
    return particles, u0


def bcc_side(n: int, copies: int) -> int | None:
    """Cells per side of a BCC lattice of n particles over ``copies`` cubic copies of the box
    (2 k^3 each), or None if n is not of that form."""
    k = round((n / copies / 2) ** (1 / 3))
    return k if 2 * k**3 * copies == n else None


def kh_rows(n: int) -> int:
    """Points per row of the Kelvin-Helmholtz lattice for about n particles (n_y ~ 2 n_x /
    sqrt(3) rows): 128 for n = 18944."""
    return max(8, int(round(np.sqrt(n * np.sqrt(3.0) / 2.0))))


def _initial_condition(q, system):
    """(Particles, box, u_initial, p_initial) of the scene's [ic] (u/p_initial None where the
    entropies are final)."""
    from . import ic as IC
    from .particles import Particles
    from .thermo import entropy_from_pressure, specific_energy
    h = q["hydro"]
    box = q["domain"]["box"]
    box = np.broadcast_to(box, (3,)).copy() if box.size == 1 else box
    icq = q["ic"]
    kind = icq["kind"]
    gamma = h["gamma"]
    u0 = None                       # specific energies the run must start with
    p0 = None                       # ... or pressures
    if kind == "glass":
        if icq["arrangement"] == "bcc":
            x = IC.bcc_lattice(bcc_side(icq["n"], int(np.prod(np.rint(box / box.min())))), box)
        else:
            x = IC.glass(icq["n"], box, seed=icq["seed"], estimator=icq["glass_estimator"])
        rho, n_H = _mass_density(icq["density"], q, system)
        mass = rho * np.prod(box) / icq["n"]
        if icq["temperature"] is not None:
            u0 = np.full(icq["n"], _specific_energy(icq["temperature"], rho, n_H, q, system))
            A = np.ones(icq["n"])               # replaced from u0 by the Simulation
        else:
            A = entropy_from_pressure(icq["pressure"], rho, gamma)
        particles = Particles(x, 0.0, mass, A)
        if icq["stars"]:
            particles = IC.add_stars(particles, IC.star_cluster(
                icq["stars"], 0.5 * box, icq["star_radius"], icq["seed"]),
                icq["star_mass"] or mass, -icq["star_age"])
    elif kind == "sod":
        ncubes = int(round(icq["length"] / icq["width"]))
        n_left = int(round(icq["n"] / (ncubes / 2 * (1 + icq["rho_right"] / icq["rho_left"]))))
        particles, box = IC.sod_tube(n_left, icq["length"], icq["width"], gamma, icq["seed"],
                                     (icq["rho_left"], 0.0, icq["p_left"]),
                                     (icq["rho_right"], 0.0, icq["p_right"]),
                                     icq["arrangement"])
    elif kind == "sedov":
        n_inject = icq["n_inject"] or (1 if h["estimator"] == "sph" else 8)
        particles, box = IC.sedov_blast(icq["n"], icq["energy"], icq["density"], box, gamma,
                                        icq["seed"], icq["u_background"], n_inject)
        # the IC's entropies encode u at the nominal density: keep u, not A
        u0 = specific_energy(particles.entropy, icq["density"], gamma)
    elif kind == "evrard":
        particles, box = IC.evrard_sphere(icq["n"], icq["mass"], icq["radius"], icq["seed"])
        u0 = np.full(icq["n"], icq["u_factor"] * system.G * icq["mass"] / icq["radius"])
    elif kind == "uniform-sphere":
        particles, box = IC.uniform_sphere(icq["n"], icq["mass"], icq["radius"], icq["seed"],
                                           turbulence=icq["turbulence"], G=system.G)
        rho = icq["mass"] / (4.0 / 3.0 * np.pi * icq["radius"] ** 3)
        u = (icq["u"] if icq["u"] is not None else
             _specific_energy(icq["temperature"], rho, None, q, system))
        u0 = np.full(icq["n"], u)
    elif kind == "plummer":
        from .particles import DARK, STAR
        particles, box = IC.plummer_sphere(icq["n"], icq["mass"], icq["a"], system.G,
                                           icq["seed"], icq["r_max"],
                                           DARK if icq["particle_kind"] == "dark" else STAR)
    elif kind == "galaxy":
        particles, u0 = _galaxy(q, system)
    elif kind == "kelvin-helmholtz":
        keys = ("rho_1", "rho_2", "u_1", "u_2", "smoothing", "pressure", "amplitude")
        particles, box, p0 = IC.kelvin_helmholtz(kh_rows(icq["n"]), gamma,
                                                 **{k: icq[k] for k in keys})
    else:  # pragma: no cover - resolve() refuses unknown kinds
        raise ValueError(kind)
    return particles, box, u0, p0


def build(resolved: dict, start=None):
    """A ready-to-run hydro.Simulation for a resolved scene, and the scene's quantities.

    Where the scene asks for an energy (a glass at a temperature, the Sedov blast energy),
    the specific energies are converted to entropies with the estimator's own density at
    t = 0 (not the nominal one), so the run starts with the energy the scene asks for.

    ``start`` = (Particles, box or None), e.g. a snapshot's, replaces the initial condition:
    a resumed run needs none (and a galaxy's takes up to an hour to settle when not cached).
    """
    from .effects import make_effect
    from .forces import Viscosity
    from .simulation import Simulation
    q = quantities(resolved)
    system = U.get_system(q["units"]["system"])
    h = q["hydro"]
    if start is None:
        particles, box, u0, p0 = _initial_condition(q, system)
    else:
        (particles, box), u0, p0 = start, None, None
    rho_floor, _ = _mass_density(h["rho_floor"], q, system)
    est_params = ({"n_neighbours": h["n_neighbours"], "rho_floor": rho_floor,
                   "mass_form": h["sph_mass_form"]}
                  if h["estimator"] == "sph" else {"backend": h["backend"]})
    visc = (Viscosity(h["alpha"], h["beta"], h["eta"], h["balsara"]) if h["viscosity"]
            else None)
    effects = [make_effect(name, p) for name, p in q["effects"].items()]
    sim = Simulation(particles, h["estimator"], box=box if q["domain"]["periodic"] else None,
                     gamma=h["gamma"], viscosity=visc, effects=effects, units=system,
                     courant=h["courant"], acc_factor=h["acc_factor"], dt_min=h["dt_min"],
                     seed=q["run"]["seed"], estimator_params=est_params,
                     u_initial=u0, p_initial=p0, timestepping=q["run"]["timestepping"],
                     dt_max=(block_dt_max(q) if q["run"]["timestepping"] == "block" else
                             q["run"]["dt_max"] or np.inf),
                     max_level=q["run"]["max_level"],
                     limiter=None if q["run"]["limiter"] == "off" else q["run"]["limiter"])
    return sim, q
