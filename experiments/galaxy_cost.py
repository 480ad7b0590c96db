"""What a galaxy run costs (issue 15): wall time per simulated Gyr, the split by phase and the
particles over the time-step levels, from a run folder (finished or still running).

- wall time per Gyr: from the snapshots' file times (the first to the last) against their
  simulated times, so a run in progress gives the rate so far;
- phases: the last snapshot's State Timing (density = neighbours + Jacobian, forces,
  effects, integrate) and EffectTiming (each effect's hooks: gravity, halo, cooling,
  star_formation, uv_field, feedback), as fractions of their sum;
- levels: the block-step levels (TimeBin) of the gas and the stars in the last snapshot
  (dt = dt_max / 2^level);
- the particle numbers, the stars formed, the energy given by feedback.

    python experiments/galaxy_cost.py runs/dwarf-small-pp [runs/dwarf-pp ...] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import h5py
import numpy as np

from hydro.units import MYR


def cost(run_dir) -> dict:
    run_dir = Path(run_dir)
    snaps = sorted(run_dir.glob("snapshot_[0-9][0-9][0-9][0-9].hdf5"))
    if len(snaps) < 2:
        raise SystemExit(f"{run_dir}: needs at least two snapshots")
    times, walls = [], []
    for s in (snaps[0], snaps[-1]):
        with h5py.File(s) as f:
            u_t = float(f["Units"].attrs["Unit time in cgs (U_t)"])
            times.append(float(f["Header"].attrs["Time"]) * u_t / MYR)
        walls.append(s.stat().st_mtime)
    with h5py.File(snaps[-1]) as f:
        st = {k: json.loads(v) for k, v in f["State"].attrs.items()}
        n = [int(x) for x in f["Header"].attrs["NumPart_ThisFile"]]
        levels = {}
        for name, g in (("gas", "PartType0"), ("stars", "PartType4")):
            if g in f and "TimeBin" in f[g]:
                lv = f[g]["TimeBin"][...]
                levels[name] = np.bincount(lv).tolist()
        born = f["PartType4"]["BirthTime"][...] if "PartType4" in f else np.zeros(0)
    dt_gyr = (times[1] - times[0]) / 1e3
    timing = st.get("Timing", {})
    phases = {k: v for k, v in timing.items() if k not in ("neighbours", "jacobian")}
    eff = st.get("EffectTiming", {})
    total = sum(phases.values())
    return {"run": str(run_dir), "t_myr": times[1], "snapshots": len(snaps),
            "wall_s": walls[1] - walls[0],
            "wall_per_gyr_h": (walls[1] - walls[0]) / dt_gyr / 3600 if dt_gyr > 0 else None,
            "particles": {"gas": n[0], "stars": n[4], "pressure": n[5]},
            "stars_formed": int((born > 0).sum()),
            "phase_fraction": {k: v / total for k, v in phases.items()} if total else {},
            "effect_fraction": {k: v / total for k, v in eff.items()} if total else {},
            "levels": levels, "dt_max_myr": st.get("Blocks", {}).get("dt_max", np.nan) * u_t / MYR,
            "steps": st.get("Step")}


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows = [cost(r) for r in a.runs]
    for r in rows:
        print(json.dumps(r))
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
