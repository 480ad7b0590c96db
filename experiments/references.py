"""External reference estimators used by the benchmarks (optional: pip install pynbody)."""
from __future__ import annotations

import numpy as np


def pynbody_density(x, threads, n_nb=50):
    """pynbody's SPH density of equal-mass points (total mass 1) in the periodic unit box:
    its KD-tree, cubic spline, h = half the distance to the n_nb-th neighbour."""
    import pynbody
    pynbody.config["number_of_threads"] = int(threads)
    pynbody.config["sph"]["smooth-particles"] = int(n_nb)
    n = len(x)
    s = pynbody.new(gas=n)
    s["pos"] = x
    s["mass"] = np.full(n, 1.0 / n)
    s.properties["boxsize"] = 1.0
    return np.asarray(s.g["rho"], dtype=np.float64)
