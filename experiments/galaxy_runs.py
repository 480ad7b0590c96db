"""The galaxy runs of issue 15 as named jobs: each is a shipped scene with overrides, run into
runs/<name> (resumed where its folder holds snapshots) and then analysed (`hydro analyse`).

    python experiments/galaxy_runs.py --list
    nohup python experiments/galaxy_runs.py dwarf-small-nofb bcd-a1-small > q1.log &

Each job runs in its own process; set NUMBA_NUM_THREADS=1 to run two queues side by side on
the 2 cores. The reduced-N versions ("-small") are what fits this machine's sessions: their
particle numbers are in the overrides below and in the README's "Galaxy runs".
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

SMALL = ["ic.n=20000", "ic.n_star=20000"]
H2SMALL = ["ic.n=20000", "ic.n_star=10000", "effects.star_formation.m_ref=2.5e5 Msun"]
H2SOLAR = ["effects.cooling.Z=1", "effects.uv_field.Z=0.02"]

# name: (scene, overrides, t_end, transient for SFR/<SFR> [Myr])
JOBS = {
    # ch. 4: the dwarf with PP feedback, the scene as shipped [L1282-L1334]
    "dwarf-small-pp": ("dwarf-small", [], "1300 Myr", 300),
    # ... at the seed's N (1e5 + 1e5): hours per Gyr, resumed over sessions
    "dwarf-pp": ("dwarf", [], "1300 Myr", 300),
    # not in the seed: twice its feedback energy (eps_sn 0.2), whether stronger kicks give the
    # ch. 4 bursts that eps_sn 0.1 does not here
    "dwarf-small-pp2x": ("dwarf-small", ["effects.feedback.eps_sn=0.2"], "1300 Myr", 300),
    # not in the seed's text: its stellar disk read by Sigma_0 = 300 Msun/pc^2 [L1291] (4.52e8
    # Msun inside 5 R_d) instead of its stated 1.5e8 Msun; whether the deeper disk gives the
    # seed's Delta M_* ~ 1.1e7 Msun [L1351] and its bursts
    "dwarf-small-sigma300": ("dwarf-small", ["ic.star_mass=4.52e8 Msun"], "1300 Myr", 300),
    # ch. 4: the dwarf without supernova feedback (FUV still on) [L1314-L1316]
    "dwarf-small-nofb": ("dwarf-small", ["effects.feedback.eps_sn=0"], "600 Myr", 200),
    # ch. 2.6: the disk's four thermal models without SN [L617-L640], at 1/5 of its N
    "disk-D-small": ("disk", SMALL + ["effects.cooling.model=D"], "300 Myr", 200),
    "disk-A-small": ("disk", SMALL + ["effects.cooling.model=A"], "300 Myr", 200),
    "disk-B-small": ("disk", SMALL + ["effects.cooling.model=B"], "300 Myr", 200),
    "disk-C-small": ("disk", SMALL + ["effects.cooling.model=C"], "300 Myr", 200),
    # ... model D at the seed's N (1e5 + 1e5)
    "disk-D": ("disk", ["effects.cooling.model=D"], "500 Myr", 200),
    # ... and with PP feedback (ch. 2.6: "with SN lower SFRs" [L635])
    "disk-D-pp": ("disk", ["effects.cooling.model=D", "effects.feedback.eps_sn=0.1"], "300 Myr",
                  200),
    # not the seed (f_sf 10): a mechanism test. If the bursts are a delay oscillation (stars
    # form tau_sf = f_sf t_ff after the gas turns unstable), a 3x longer delay should show it
    "dwarf-small-fsf30": ("dwarf-small", ["effects.star_formation.f_sf=30"], "800 Myr", 300),
    # a second realisation of dwarf-small-sigma300 (IC and run seeds 2: its own settled IC)
    "dwarf-small-sigma300-s2": ("dwarf-small", ["ic.star_mass=4.52e8 Msun", "run.seed=2",
                                                "ic.seed=2"], "1300 Myr", 300),
    # the seed's other scheme [L546] (which one ch. 4 used is not stated): stars form with
    # probability 1 - exp(-dt/tau_sf) while unstable, so before the gas has collapsed further;
    # whether that moves star formation to the seed's n = 1-10 cm^-3 [L1347] and gives bursts
    "dwarf-small-stochastic": ("dwarf-small", ["effects.star_formation.scheme=stochastic"],
                               "1300 Myr", 300),
    # ... a second realisation (run seed 2: other star-formation draws, the same settled IC)
    "dwarf-small-stochastic-s2": ("dwarf-small", ["effects.star_formation.scheme=stochastic",
                                                  "run.seed=2"], "1300 Myr", 300),
    # ch. 4: "we do not account for dust extinction of UV light" [L1266], read as no natal-cloud
    # ramp (the full FUV from birth, not 25 % rising to 100 % at 4 Myr): more UV right after a
    # burst, which could quench star formation galaxy-wide and synchronise the next one
    "dwarf-small-nonatal": ("dwarf-small", ["effects.star_formation.scheme=stochastic",
                                            "effects.uv_field.natal=false"], "1300 Myr", 300),
    "disk-D-pp-small": ("disk", SMALL + ["effects.feedback.eps_sn=0.1"], "300 Myr", 200),
    # ch. 5: the BCD grid at 2/5 of its N, to the seed's ~1500 Myr [L1611]
    "bcd-a1-small": ("bcd-a1", SMALL, "1500 Myr", 200),
    "bcd-a2-small": ("bcd-a2", SMALL, "1500 Myr", 200),
    "bcd-b2-small": ("bcd-b2", SMALL, "1500 Myr", 200),
    "bcd-b1-small": ("bcd-b1", SMALL, "1500 Myr", 200),
    # ch. 6: the mu x Z grid of the H2 dwarf at 1/10 of its N (m_gas 5000 Msun, seed ~500)
    "h2-mu3.5-z0.2-small": ("dwarf-h2", H2SMALL, "100 Myr", 50),
    "h2-mu17.5-z0.2-small": ("dwarf-h2", H2SMALL + ["effects.h2.mu=17.5"], "100 Myr", 50),
    "h2-mu3.5-z1-small": ("dwarf-h2", H2SMALL + H2SOLAR, "100 Myr", 50),
    "h2-mu17.5-z1-small": ("dwarf-h2", H2SMALL + H2SOLAR + ["effects.h2.mu=17.5"], "100 Myr",
                           50),
    "h2-cool-z1-small": ("dwarf-h2", H2SMALL + H2SOLAR + ["effects.cooling.h2_cooling=true"],
                         "100 Myr", 50),
    "h2-fsf2.5-z1-small": ("dwarf-h2", H2SMALL + H2SOLAR + ["effects.star_formation.f_sf=2.5"],
                           "100 Myr", 50),
    "h2-fsf20-z1-small": ("dwarf-h2", H2SMALL + H2SOLAR + ["effects.star_formation.f_sf=20"],
                          "100 Myr", 50),
    # the resolution trend: the mu 3.5, Zsun point at half the small grid's N (m_gas 1e4)
    "h2-mu3.5-z1-half": ("dwarf-h2", ["ic.n=10000", "ic.n_star=5000",
                                      "effects.star_formation.m_ref=5e5 Msun"] + H2SOLAR,
                         "100 Myr", 50),
    # ... at twice the small grid's N (m_gas 2500 Msun) and at the seed's (the scene as shipped)
    "h2-mu3.5-z1-double": ("dwarf-h2", ["ic.n=40000", "ic.n_star=20000",
                                        "effects.star_formation.m_ref=1.25e5 Msun"] + H2SOLAR,
                           "100 Myr", 50),
    "h2-mu3.5-z1-full": ("dwarf-h2", H2SOLAR, "100 Myr", 50),
    # ch. 3.5: the feedback methods in the dIrr
    "dirr-kf": ("dirr-feedback", ["effects.feedback.method=kf"], "300 Myr", 100),
    "dirr-pp": ("dirr-feedback", ["effects.feedback.method=pp"], "300 Myr", 100),
    "dirr-sp": ("dirr-feedback", ["effects.feedback.method=sp"], "300 Myr", 100),
}


def run_job(name: str, root: Path) -> int:
    scene, sets, t_end, transient = JOBS[name]
    out = root / name
    args = [sys.executable, "-m", "hydro", "run", scene, "--out", str(out)]
    for s in sets + [f"run.t_end={t_end}"]:
        args += ["--set", s]
    if any(out.glob("snapshot_*.hdf5")):
        args.append("--resume")
    print("+", " ".join(args), flush=True)
    rc = subprocess.call(args)
    if rc != 0:
        return rc
    ana = [sys.executable, "-m", "hydro", "analyse", str(out), "--transient", str(transient)]
    print("+", " ".join(ana), flush=True)
    return subprocess.call(ana)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("jobs", nargs="*", help="job names (see --list)")
    p.add_argument("--list", action="store_true", help="list the jobs and stop")
    p.add_argument("--root", default="runs", help="folder of the run folders (default runs)")
    a = p.parse_args(argv)
    if a.list or not a.jobs:
        for k, (scene, sets, t_end, _) in JOBS.items():
            print(f"{k:20s} {scene:14s} to {t_end:9s} {' '.join(sets)}")
        return 0
    bad = [j for j in a.jobs if j not in JOBS]
    if bad:
        p.error(f"unknown job(s) {', '.join(bad)}; see --list")
    for j in a.jobs:
        rc = run_job(j, Path(a.root))
        print(f"{j}: exit {rc}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
