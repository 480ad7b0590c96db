"""Fi's thermal equilibrium at fixed density, against ours: a uniform periodic box of gas (no
stars, so G0 = 0; no self-gravity) evolved by Fi's ISM model (AMUSE Fi, see fi_dwarf.py and
README "Optional dependencies") until its temperature settles, beside hydro.ism's
equilibrium for model D at the same n_H.

    python experiments/fi_box.py 1 5 30          # n_H [cm^-3]
"""
import argparse

import numpy as np

from fi_dwarf import M_H, X_H, hydrogen_density, new_fi, temperature


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("n_h", type=float, nargs="+", help="hydrogen densities [cm^-3]")
    ap.add_argument("--z", type=float, default=0.2,
                    help="our model's metallicity [Zsun]; Fi's is compiled in (0.2)")
    ap.add_argument("--n", type=int, default=1000, help="particles per box (1000)")
    ap.add_argument("--myr", type=float, default=20.0, help="evolution time [Myr] (20)")
    a = ap.parse_args(argv)

    from amuse.datamodel import Particles
    from amuse.units import units
    try:
        from hydro.ism.equilibrium import equilibrium_curve
        from hydro.ism.model import ThermalModel
        ours = equilibrium_curve(ThermalModel(model="D", Z=a.z, G0=0.0, zeta_cr=1.8e-17),
                                 np.array(a.n_h)).T
    except ImportError:                   # the AMUSE venv need not hold the project
        ours = [np.nan] * len(a.n_h)
    rng = np.random.default_rng(1)
    for n_h, t_ours in zip(a.n_h, ours):
        rho = n_h * M_H / X_H | units.g / units.cm ** 3
        side = ((a.n * (1000 | units.MSun)) / rho) ** (1.0 / 3)
        gas = Particles(a.n)
        gas.mass = 1000 | units.MSun
        gas.position = (rng.random((a.n, 3)) - 0.5) * side.value_in(units.kpc) | units.kpc
        gas.velocity = np.zeros((a.n, 3)) | units.kms
        gas.u = 100 | units.kms ** 2
        fi = new_fi("periodic", redirection="null")
        p = fi.parameters
        p.periodic_box_size = side
        p.self_gravity_flag = False
        p.radiation_flag = True
        p.zeta_cr_ion_rate = 1.8e-17 | units.s ** -1
        p.timestep = 0.1 | units.Myr
        fi.gas_particles.add_particles(gas)
        fi.evolve_model(a.myr | units.Myr)
        t_fi = temperature(np.median(fi.gas_particles.u.value_in(units.kms ** 2)))
        n_fi = hydrogen_density(np.median(fi.gas_particles.rho.value_in(units.g / units.cm ** 3)))
        print(f"n_H {n_h:g} cm^-3 (Fi's SPH estimate {n_fi:.3g}): Fi {t_fi:.1f} K, "
              f"ours (model D, Z {a.z:g}) {t_ours:.1f} K")
        fi.stop()


if __name__ == "__main__":
    main()
