"""The TetGen tessellation backend against Qhull (issue 17): bare Delaunay calls and the DTFE
density (open and periodic), interleaved in one process, best of ``--repeat``, with the
largest |rho_tetgen / rho_qhull - 1| and, for the periodic density, the share of its time
spent in the tessellation calls (stats["time_tessellate"]: the floor the rest of the step
is measured against).

    python experiments/bench_tetgen.py                    # N = 32768 and 1e5, 4 sets
    python experiments/bench_tetgen.py --n 32768 --sets uniform

Writes experiments/output/bench_tetgen/bench_tetgen.{json,md}.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.spatial import Delaunay

import dtfe
from dtfe.backends import triangulate
from dtfe.periodic import periodic_tessellation
from timing import best_of

BOX = np.ones(3)


def make(kind, n, rng):
    x = rng.random((n, 3))
    if kind == "sheet":
        x[:, 2] = np.mod(0.5 + 0.02 * rng.standard_normal(n), 1.0)
    elif kind == "filament":
        x[:, :2] = np.mod(0.5 + 0.02 * rng.standard_normal((n, 2)), 1.0)
    elif kind == "clumps":
        k = n // 2
        c = rng.random((32, 3))
        x[:k] = np.mod(c[rng.integers(0, 32, k)] + 0.01 * rng.standard_normal((k, 3)), 1.0)
    return x


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[32768, 100000])
    ap.add_argument("--sets", nargs="+", default=["uniform", "sheet", "filament", "clumps"],
                    choices=["uniform", "sheet", "filament", "clumps"])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--out", default="experiments/output/bench_tetgen")
    a = ap.parse_args(argv)
    if not dtfe.tetgen_available():
        ap.error("needs tetgenpy: pip install -e '.[tetgen]'")
    rng = np.random.default_rng(17)
    warm = rng.random((2000, 3))
    for b in ("qhull", "tetgen"):
        dtfe.density(warm, 1.0, box=1.0, backend=b)
    rows = []
    for n in a.n:
        for kind in a.sets:
            x = make(kind, n, rng)
            m = np.full(n, 1.0 / n)
            t = {}
            for rep in range(a.repeat):          # interleaved: the load is shared alike
                for name, fn in (
                        ("bare_qhull", lambda: Delaunay(x)),
                        ("bare_tetgen", lambda: triangulate(x, "tetgen")),
                        ("open_qhull", lambda: dtfe.density(x, m, backend="qhull")),
                        ("open_tetgen", lambda: dtfe.density(x, m, backend="tetgen")),
                        ("periodic_qhull", lambda: periodic_tessellation(x, BOX, "qhull")),
                        ("periodic_tetgen", lambda: periodic_tessellation(x, BOX, "tetgen"))):
                    dt, out = best_of(fn, 1)
                    if name not in t or dt < t[name][0]:
                        t[name] = (dt, out)
            ro, rt = t["open_qhull"][1], t["open_tetgen"][1]
            ok = ~np.isnan(ro)
            rho_p = dtfe.density(x, m, box=1.0, backend="qhull")
            rho_pt = dtfe.density(x, m, box=1.0, backend="tetgen")
            pq, pt = t["periodic_qhull"][1], t["periodic_tetgen"][1]
            row = {"set": kind, "n": n, "s": {k: v[0] for k, v in t.items()},
                   "ratio_bare": t["bare_tetgen"][0] / t["bare_qhull"][0],
                   "ratio_open": t["open_tetgen"][0] / t["open_qhull"][0],
                   "ratio_periodic": t["periodic_tetgen"][0] / t["periodic_qhull"][0],
                   "tessellate_share_periodic_qhull": pq.stats["time_tessellate"]
                   / t["periodic_qhull"][0],
                   "tessellate_share_periodic_tetgen": pt.stats["time_tessellate"]
                   / t["periodic_tetgen"][0],
                   "max_rel_diff_open": float(np.max(np.abs(rt[ok] / ro[ok] - 1.0))),
                   "max_rel_diff_periodic": float(np.max(np.abs(rho_pt / rho_p - 1.0)))}
            rows.append(row)
            print(f"{kind:9s} N={n:6d}: bare tetgen/qhull {row['ratio_bare']:.3f}, DTFE open "
                  f"{row['ratio_open']:.3f}, periodic tessellation {row['ratio_periodic']:.3f}"
                  f" ({t['periodic_tetgen'][0]:.2f} s against {t['periodic_qhull'][0]:.2f} s; "
                  f"tessellation calls {row['tessellate_share_periodic_tetgen']:.0%} of it, "
                  f"{row['tessellate_share_periodic_qhull']:.0%} with Qhull), max rel diff "
                  f"{row['max_rel_diff_open']:.1e} / {row['max_rel_diff_periodic']:.1e}",
                  flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "bench_tetgen.json").write_text(json.dumps(rows, indent=1))
    L = ["| set | N | bare tetgen / qhull | DTFE open | periodic tessellation | periodic [s] "
         "tetgen / qhull | tessellation calls' share (tetgen / qhull) | max rel diff open / "
         "periodic |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r['set']} | {r['n']} | {r['ratio_bare']:.3f} | {r['ratio_open']:.3f} | "
                 f"**{r['ratio_periodic']:.3f}** | {r['s']['periodic_tetgen']:.2f} / "
                 f"{r['s']['periodic_qhull']:.2f} | "
                 f"{r['tessellate_share_periodic_tetgen']:.0%} / "
                 f"{r['tessellate_share_periodic_qhull']:.0%} | "
                 f"{r['max_rel_diff_open']:.1e} / {r['max_rel_diff_periodic']:.1e} |")
    (out / "bench_tetgen.md").write_text("\n".join(L) + "\n")
    print("\n".join(L))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
