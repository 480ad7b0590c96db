"""Feedback hard cases (issue 13): a star's supernova energy in cold dense gas, by each
method, and a young cluster of a hundred overlapping pressure particles.

The shipped scene ``feedback-cold-cloud``: a periodic 180 pc glass of n_H = 100 cm^-3 at
50 K (2.0e7 Msun, N = 1e4 particles of 2000 Msun: the seed's ch. 4 dwarf resolution) with
model D cooling and one 500 Msun star (a new star of that dwarf) at the centre born at t = 0,
whose eps_sn n_sn E_sn m_* = 4.5e50 erg enter at a constant rate over 30 Myr (eq. 3.16),
block time steps, dt_min = 1 yr. Cases:

- ``none``: the same without feedback energy (eps_sn = 0), the baseline: the cold gas cools
  too (50 K -> ~20 K), and "kept" compares the others with it;
- ``sp``, ``kf``, ``pp``: the one star with each method;
- ``cluster``: PP with the same stellar mass as 100 stars of 5 Msun uniform in a sphere of
  5 pc radius (a hundred overlapping pressure particles).

Each case is an ordinary run folder (``--out``/<case>, snapshots every Myr), resumed where it
stopped when the script is run again (hydro run's restart). For each finished case the
script reports the energy injected, the energy radiated by the cooling, the kinetic energy
at the end, the change of the thermal energy and what the pressure particles still hold, so
the fraction of the injected energy the gas keeps (the seed's over-cooling argument, ch.
2.5.3), the energy balance (E - injected + radiated against its start), the steps and the
wall time; written to <out>/hard_cases.json.

    python experiments/feedback_hard_cases.py [--cases sp kf pp cluster] [--n 10000]
        [--t-end "30 Myr"] [--out runs/feedback-hard-cases]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from hydro import scene as S
from hydro.run import Runner
from hydro.units import MYR

CASES = {"none": ["effects.feedback.eps_sn=0"], "sp": ["effects.feedback.method=sp"], "kf": ["effects.feedback.method=kf"],
         "pp": ["effects.feedback.method=pp"],
         "cluster": ["effects.feedback.method=pp", "ic.stars=100", "ic.star_mass='5 Msun'",
                     "ic.star_radius='5 pc'"]}


def run_case(case, n, t_end, out: Path) -> dict:
    r = S.load("feedback-cold-cloud", [*CASES[case], f"ic.n={n}", f"run.t_end='{t_end}'",
                                       "run.log_every=2000"])
    folder = out / case
    snaps = sorted(folder.glob("snapshot_*.hdf5"))
    if snaps:
        from hydro.run import run_id_of
        if run_id_of(snaps[-1])[1] >= S.quantities(r)["run"]["t_end"] * (1 - 1e-12):
            return None                            # finished (resuming at t_end is refused)
    runner = Runner(r, out=folder, resume=bool(snaps))
    if not snaps:
        e0 = runner.sim.energy()
        (folder / "hard_case_start.json").write_text(json.dumps({"energy0": e0}))
    wall = time.time()
    runner.run()
    sim = runner.sim
    start = json.loads((folder / "hard_case_start.json").read_text())
    e = sim.energy()
    fb = next(x for x in sim.effects if x.name == "feedback")
    cool = next(x for x in sim.effects if x.name == "cooling")
    erg = sim.units.energy
    injected = fb.injected * erg
    radiated = getattr(cool, "radiated", 0.0) * erg
    kinetic = e["kinetic"] * erg
    d_thermal = (e["thermal"] - start["energy0"]["thermal"]) * erg
    held = e["effects"] * erg
    c0 = start["energy0"]["total"] - start["energy0"]["injected"]
    # total - injected (feedback and radiated) against its start, over the feedback energy
    # (over the total energy for the baseline without feedback)
    balance = (e["total"] - e["injected"] - c0) / (fb.injected or abs(c0))
    return {"case": case, "n": n, "t_myr": sim.t * sim.units.time / MYR,
            "injected_erg": injected, "radiated_erg": radiated, "kinetic_erg": kinetic,
            "thermal_change_erg": d_thermal, "thermal_erg": e["thermal"] * erg,
            "held_by_pp_erg": held,
            "energy_balance_error": balance,
            "steps": sim.step_count,
            "updates": int(sim.blocks.updates) if sim.blocks is not None else None,
            "wall_s_this_session": time.time() - wall}


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--t-end", default="30 Myr")
    ap.add_argument("--out", default="runs/feedback-hard-cases")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "hard_cases.json"
    rows = json.loads(path.read_text()) if path.exists() else {}
    for case in a.cases:
        print(f"feedback hard case {case}: N = {a.n} to {a.t_end}", flush=True)
        row = run_case(case, a.n, a.t_end, out)
        if row is None:
            print(f"{case}: finished before; its numbers are in {path}")
            continue
        print(json.dumps(row), flush=True)
        rows[case] = row
        base = rows.get("none")
        for r in rows.values():
            if base is not None and r["case"] != "none":
                # what the gas keeps of the injected energy, against the run without it
                r["kept_fraction"] = (r["kinetic_erg"] + r["thermal_erg"] + r["held_by_pp_erg"]
                                      - base["kinetic_erg"] - base["thermal_erg"]) / r["injected_erg"]
                r["kinetic_fraction"] = (r["kinetic_erg"] - base["kinetic_erg"]) / r["injected_erg"]
        path.write_text(json.dumps(rows, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
