"""Time series from a run folder's run.log: the key=value numbers of its progress lines.

A progress line (hydro.run.Runner._status) reads
``[####......]  20.0% step 40 t=4 Myr dt=0.1 Myr N=8000 cold=0.1 warm=0.8 ... ETA 0m12s``:
t and dt in Myr for physical unit systems (code units without), N the particle count, then
the effects' diagnostics (cold and warm mass fractions, T_median [K], stars, M_star, SFR,
...). A resumed run appends to the log from its last snapshot on ("resumed run ... at t =
..."); the lines of the earlier session after that time are dropped.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

_NUMBER = re.compile(r"(?<![\w.])([A-Za-z_]\w*)=([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)"
                     r"(?=\s|$)")
_STEP = re.compile(r"\bstep (\d+)\b")
_RESUMED = re.compile(r"^resumed run .* at t = ([-+0-9.eE]+)")


def log_series(run_dir) -> dict[str, np.ndarray]:
    """{key: values} of the progress lines of ``run_dir/run.log`` (NaN where a line lacks
    the key; empty dict without a log or progress lines); "t" is the time (Myr or code
    units, as logged), "step" the step count."""
    path = Path(run_dir) / "run.log"
    if not path.exists():
        return {}
    rows = []
    for line in path.read_text().splitlines():
        resumed = _RESUMED.match(line)
        if resumed:                                  # the earlier session's lines after it
            t = float(resumed.group(1))              # are redone by this one
            while rows and rows[-1]["t"] > t * (1 + 1e-12):
                rows.pop()
        if not line.startswith("["):
            continue
        row = {k: float(v) for k, v in _NUMBER.findall(line)}
        step = _STEP.search(line)
        if step:
            row["step"] = float(step.group(1))
        if "t" in row:
            rows.append(row)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return {k: np.array([r.get(k, np.nan) for r in rows]) for k in keys}
