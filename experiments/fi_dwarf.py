"""The seed's own code on our galaxy: run Fi (Pelupessy 2005's TreeSPH code, through AMUSE) from
one of our settled galaxy ICs with the seed's ch. 4 parameters, and write its star formation
rate in bins, the temperature of its dense gas, and gas states every 100 Myr.

What it compares: the same particles (our settled `dwarf-small` IC, snapshot_0000.hdf5 of a
run folder) evolved by Fi's SPH, ISM model, star formation and pressure-particle feedback,
so that a difference from our run is the codes', not the initial conditions'.

Fi's parameters here (the seed's ch. 4 values where it gives them): the fixed halo
`isoct_2_20_02.halo` shipped with Fi (the ch. 4 halo: rho_0 0.02 Msun/pc^3, core 2 kpc,
cut-off 20 kpc), its ISM model with the stars' FUV (radiation_flag), zeta_CR 1.8e-17 s^-1
[L1264], the Gerritsen delay scheme with f_sf 10, eps_sf 0.25, M_ref 1e5 Msun [L1270],
pressure particles ('pres') with eps_sn 0.1 over 30 Myr and no lag [L1276], Fi's 64
neighbours, eps = h for the gas and 30 pc for the stars, a 1.25 Myr base step. Anything else
with --set (SI units for quantities).

Not a project dependency. AMUSE's Fi is compiled for solar metallicity; the ch. 4 dwarf is
0.2 Zsun, so build it with `metallicity='0.2-solar'` in src/globals_template.h (README
"Optional dependencies"). AMUSE does not add the stars Fi forms to its particle sets, so the
star formation is measured by the gas mass that Fi's star formation takes (eps_sf of a
particle, or all of it; Fi returns no mass to the gas).

    python experiments/fi_dwarf.py runs/dwarf-small-pp/snapshot_0000.hdf5 runs/fi-dwarf-small
"""
import argparse
import json
import os
import time

import numpy as np

M_H, K_B = 1.6726e-24, 1.3807e-16
X_H = 0.744                   # hydrogen mass fraction of Fi's 0.2-solar abundances (He/H 0.085)
MU_NEUTRAL = 1.24             # mean molecular weight of neutral gas, for T from u


def hydrogen_density(rho_cgs):
    """n_H [cm^-3] of Fi's gas from its mass density [g cm^-3]."""
    return rho_cgs * X_H / M_H


def temperature(u_kms2):
    """T [K] of neutral gas from Fi's specific internal energy [(km/s)^2]."""
    return u_kms2 * 1e10 * 2.0 / 3.0 * MU_NEUTRAL * M_H / K_B


def new_fi(mode="normal", **options):
    """An AMUSE Fi in kpc and 1e9 Msun (G = 1; the units of Fi's halo files)."""
    from amuse.community.fi.interface import Fi
    from amuse.units import nbody_system, units
    return Fi(nbody_system.nbody_to_si(1e9 | units.MSun, 1 | units.kpc), mode=mode,
              channel_type="sockets", **options)


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("snapshot", help="our settled IC (snapshot_0000.hdf5 of a dwarf run)")
    ap.add_argument("out", help="output folder (sfr.csv, state_NNNN.npz, summary.json)")
    ap.add_argument("--myr", type=float, default=1300.0, help="end time [Myr] (1300)")
    ap.add_argument("--every", type=float, default=10.0, help="bin and report interval [Myr]")
    ap.add_argument("--transient", type=float, default=300.0,
                    help="summary statistics after this time [Myr]")
    ap.add_argument("--eps-sn", type=float, default=0.1, help="supernova efficiency (0.1)")
    ap.add_argument("--dt", type=float, default=1.25, help="Fi's base (longest) step [Myr]")
    ap.add_argument("--nostars", action="store_true", help="leave the initial stars out")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="other Fi parameters (SI units for quantities)")
    return ap.parse_args(argv)


def summary(t, sfr, t0):
    """Mean, std/mean, highest bin and the autocorrelation at 160 / 170 Myr after t0."""
    x = sfr[t > t0]
    d = x - x.mean()
    dt = t[1] - t[0]

    def ac(lag):
        k = int(round(lag / dt))
        return float(np.sum(d[:-k] * d[k:]) / np.sum(d * d)) if 0 < k < x.size else None
    return {"after_myr": t0, "mean": float(x.mean()), "std_over_mean": float(x.std() / x.mean()),
            "max_over_mean": float(x.max() / x.mean()), "ac_160": ac(160.0), "ac_170": ac(170.0)}


def main(a):
    import h5py
    from amuse.datamodel import Particles
    from amuse.support.exceptions import AmuseException
    from amuse.units import units

    os.makedirs(a.out, exist_ok=True)
    time_unit = ((1 | units.kpc) / (1 | units.kms)).value_in(units.Myr)   # our code time
    with h5py.File(a.snapshot, "r") as f:
        g, s = f["PartType0"], f["PartType4"]
        gas = Particles(len(g["Masses"]))
        gas.mass = g["Masses"][:] | units.MSun
        gas.position = g["Coordinates"][:] | units.kpc
        gas.velocity = g["Velocities"][:] | units.kms
        gas.u = g["InternalEnergy"][:] | units.kms ** 2
        gas.h_smooth = g["SmoothingLength"][:] | units.kpc
        stars = Particles(len(s["Masses"]))
        stars.mass = s["Masses"][:] | units.MSun
        stars.position = s["Coordinates"][:] | units.kpc
        stars.velocity = s["Velocities"][:] | units.kms
        tform = s["BirthTime"][:] * time_unit

    fi = new_fi(redirection="file", redirect_file=os.path.join(a.out, "fi_worker.log"))
    p = fi.parameters
    p.fixed_halo_flag = True
    p.halofile = "isoct_2_20_02.halo"
    p.radiation_flag = True
    p.zeta_cr_ion_rate = 1.8e-17 | units.s ** -1
    p.star_formation_flag = True
    p.star_formation_mode = "gerritsen"
    p.star_form_delay_fac = 10.0
    p.star_form_eff = 0.25
    p.star_form_mass_crit = 1e5 | units.MSun
    p.feedback = "pres"
    p.supernova_eff = a.eps_sn
    p.supernova_duration = 30 | units.Myr
    p.t_supernova_start = 0 | units.Myr
    p.n_smooth = 64
    p.eps_is_h_flag = True
    p.epsilon_squared = (0.03 | units.kpc) ** 2
    p.timestep = a.dt | units.Myr
    p.integrate_entropy_flag = True
    for kv in a.set:
        k, v = kv.split("=", 1)
        old = getattr(p, k)
        setattr(p, k, (float(v) | old.unit) if hasattr(old, "unit") else
                (v.lower() in ("1", "true") if isinstance(old, bool) else type(old)(v)))
    with open(os.path.join(a.out, "fi_parameters.txt"), "w") as fh:
        fh.write(str(p) + "\n")

    fi.gas_particles.add_particles(gas)
    if not a.nostars:
        fi.star_particles.add_particles(stars)
        fi.star_particles.tform = tform | units.Myr
    m_gas0 = fi.gas_particles.mass.value_in(units.MSun).copy()

    rows, t, formed_before, wall0 = [], 0.0, 0.0, time.time()
    while t < a.myr - 1e-9:
        t = min(t + a.every, a.myr)
        fi.evolve_model(t | units.Myr)
        gp = fi.gas_particles
        try:
            m_gas = gp.mass.value_in(units.MSun)
        except AmuseException:            # gas particles Fi turned wholly into stars
            fi.update_particle_set()
            gp = fi.gas_particles
            m_gas = gp.mass.value_in(units.MSun)
        formed = float(m_gas0.sum() - m_gas.sum())
        sfr = (formed - formed_before) / (a.every * 1e6)
        formed_before = formed
        n_h = hydrogen_density(gp.rho.value_in(units.g / units.cm ** 3))
        temp = temperature(gp.u.value_in(units.kms ** 2))
        dense = (n_h >= 3.0) & (n_h < 12.0)
        t_dense = np.percentile(temp[dense], [10, 50, 90]) if dense.any() else [np.nan] * 3
        rows.append((t, sfr, formed, int(dense.sum()), *t_dense))
        print(f"t={t:.0f} Myr SFR={sfr:.4f} Msun/yr formed={formed:.3e} Msun; gas {len(gp)}; n_H 3-12: "
              f"{dense.sum()} particles at T {np.round(t_dense, 0)} K; "
              f"wall {time.time() - wall0:.0f} s", flush=True)
        np.savetxt(os.path.join(a.out, "sfr.csv"), np.array(rows), delimiter=",", comments="",
                   header="t_myr,sfr_msun_per_yr,formed_msun,n_dense,T10_dense,T50_dense,"
                          "T90_dense")
        if abs(t / 100.0 - round(t / 100.0)) < 1e-9:
            np.savez(os.path.join(a.out, f"state_{int(round(t)):04d}.npz"),
                     gas_pos=gp.position.value_in(units.kpc),
                     gas_vel=gp.velocity.value_in(units.kms), gas_u=gp.u.value_in(units.kms ** 2),
                     gas_rho=gp.rho.value_in(units.MSun / units.kpc ** 3), gas_mass=m_gas)
    fi.stop()
    r = np.array(rows)
    out = {"fi_dwarf": vars(a), "formed_msun": formed, "wall_s": time.time() - wall0}
    if r[-1, 0] > a.transient + 20 * a.every:
        out["sfr"] = summary(r[:, 0] - a.every / 2, r[:, 1], a.transient)
    with open(os.path.join(a.out, "summary.json"), "w") as fh:
        json.dump(out, fh, indent=1)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main(parse())
