"""One star's pressure-particle feedback in ours and in Fi (AMUSE): the `feedback-cold-cloud`
glass (periodic 180 pc box, a 500 Msun star born at t = 0 at the centre, eps_sn 0.1, cooling
off in both codes), the gas's kinetic and thermal energy at 1, 2, 5 and 10 Myr.

Two steps, in two venvs (AMUSE is not a project dependency; README "Optional dependencies"):

    python experiments/fi_cloud.py ours out.npz            # the project's venv: IC + our run
    python experiments/fi_cloud.py fi out.npz [--eps-sn 0]  # the AMUSE venv: Fi on that IC

Energies in Msun (km/s)^2; the star's due energy is eps_sn n_sn E_sn m_* t / 30 Myr
(7.54e6 at 10 Myr for eps_sn 0.1).
"""
import argparse

import numpy as np

TIMES = (1.0, 2.0, 5.0, 10.0)      # Myr


def ours(path, n):
    from hydro import scene as S
    from hydro.units import MYR
    r = S.load("feedback-cold-cloud", [f"ic.n={n}", "effects.feedback.method=pp",
                                       "run.timestepping=global", "effects.cooling.model=none"])
    sim, _ = S.build(r)
    p, ng = sim.particles, sim.n_gas
    u = p.entropy[:ng] * sim.dens.rho[:ng] ** (sim.gamma - 1) / (sim.gamma - 1)
    np.savez(path, pos=p.pos[:ng], vel=p.vel[:ng], mass=p.mass[:ng], u=u, spos=p.pos[ng:],
             smass=p.mass[ng:], box=np.asarray(sim.box))
    marks = list(TIMES)
    while marks:
        sim.step(min(sim.timestep(), marks[-1] * MYR / sim.units.time - sim.t))
        t = sim.t * sim.units.time / MYR
        if t >= marks[0] - 1e-9:
            v = p.vel[:ng]
            e = sim.energy()
            print(f"ours t={marks.pop(0):g} Myr: E_kin gas {0.5 * (p.mass[:ng] * (v ** 2).sum(1)).sum():.4e}"
                  f", injected {e['injected']:.4e}", flush=True)


def fi(path, eps_sn, n_smooth):
    from amuse.datamodel import Particles
    from amuse.units import units

    from fi_dwarf import new_fi
    d = np.load(path)
    code = new_fi("periodic", redirection="null")
    p = code.parameters
    p.periodic_box_size = float(d["box"][0]) | units.kpc
    p.self_gravity_flag = False
    p.radiation_flag = False
    p.star_formation_flag = False
    p.feedback = "pres"
    p.supernova_eff = eps_sn
    p.supernova_duration = 30 | units.Myr
    p.t_supernova_start = 0 | units.Myr
    p.timestep = 0.1 | units.Myr
    p.n_smooth = n_smooth
    g = Particles(len(d["mass"]))
    g.mass = d["mass"] | units.MSun
    g.position = (d["pos"] - d["box"] / 2) | units.kpc      # Fi's box is centred on 0
    g.velocity = d["vel"] | units.kms
    g.u = d["u"] | units.kms ** 2
    code.gas_particles.add_particles(g)
    s = Particles(1)
    s.mass = d["smass"] | units.MSun
    s.position = (d["spos"] - d["box"] / 2) | units.kpc
    s.velocity = [[0.0, 0.0, 0.0]] | units.kms
    code.star_particles.add_particles(s)
    code.star_particles.tform = 0 | units.Myr
    e_th0 = float((d["mass"] * d["u"]).sum())
    for t in TIMES:
        code.evolve_model(t | units.Myr)
        v = code.gas_particles.velocity.value_in(units.kms)
        m = code.gas_particles.mass.value_in(units.MSun)
        u = code.gas_particles.u.value_in(units.kms ** 2)
        print(f"fi t={t:g} Myr: E_kin gas {0.5 * (m * (v ** 2).sum(1)).sum():.4e}, "
              f"E_th - E_th(0) {(m * u).sum() - e_th0:+.4e}", flush=True)
    code.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("code", choices=("ours", "fi"), help="which code runs")
    ap.add_argument("npz", help="the IC file (written by 'ours', read by 'fi')")
    ap.add_argument("--n", type=int, default=2000, help="gas particles (ours; 2000)")
    ap.add_argument("--eps-sn", type=float, default=0.1, help="Fi's supernova efficiency")
    ap.add_argument("--n-smooth", type=int, default=50, help="Fi's neighbour number (50)")
    a = ap.parse_args(argv)
    if a.code == "ours":
        ours(a.npz, a.n)
    else:
        fi(a.npz, a.eps_sn, a.n_smooth)


if __name__ == "__main__":
    main()
