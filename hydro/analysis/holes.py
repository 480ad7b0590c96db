"""Holes in a face-on HI column map (seed ch. 3.5 [L1056, L1121] and ch. 4 [L1302]: KF and
PP feedback give "holes and shells", thermal feedback and none a smooth or spiral disk).

A hole is a connected set of map pixels (4-connectivity) whose column is below ``contrast``
times the median column of their annulus about the centre,

    N_HI(x, y) < contrast * median{N_HI : |R - R(x, y)| < dR / 2},

that lies wholly inside the disk: every pixel of the set and every pixel next to it is in an
annulus whose median column is at least ``N_min`` [cm^-2]. Sets that touch the disk's edge
are indentations, not holes, and are not counted; nor are sets smaller than a circle of
diameter ``min_diameter`` [kpc] (the resolution: a few pixels, or the gas smoothing length).

Size of a hole: the diameter of the circle of its area, D = 2 sqrt(A / pi) [kpc].
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from .maps import MapGrid


def annulus_median(N, grid: MapGrid, dR: float) -> np.ndarray:
    """(n, n) map of the median of ``N`` over the annulus of width ``dR`` [kpc] that holds
    each pixel's centre."""
    k = np.floor(grid.radius() / dR).astype(np.int64)
    med = np.asarray(ndimage.median(N, k, np.arange(k.max() + 1)), dtype=float)
    return np.nan_to_num(med)[k]


def find_holes(N, grid: MapGrid, contrast: float = 0.3, N_min: float = 1e19,
               dR: float | None = None, min_diameter: float | None = None) -> dict:
    """The holes of the column map ``N`` [cm^-2] on ``grid`` (module docstring). ``dR``:
    annulus width [kpc] (default 4 pixels); ``min_diameter`` [kpc] (default 2 pixels).

    Returns {"count", "diameters_kpc" (largest first), "centres_kpc" ((count, 2)),
    "area_fraction" (of the disk), "disk_radius_kpc" (largest R in the disk), "labels"
    ((n, n) int map: 0 outside holes, i + 1 in hole i of the lists), and the settings}."""
    if not 0.0 < contrast < 1.0:
        raise ValueError(f"hole contrast {contrast} must lie in (0, 1); e.g. 0.3")
    N = np.asarray(N, dtype=float)
    dR = 4.0 * grid.pixel if dR is None else float(dR)
    dmin = 2.0 * grid.pixel if min_diameter is None else float(min_diameter)
    med = annulus_median(N, grid, dR)
    disk = med >= N_min
    low = disk & (N < contrast * med)
    lab, n = ndimage.label(low)
    settings = {"contrast": contrast, "N_min_cm2": N_min, "annulus_kpc": dR,
                "min_diameter_kpc": dmin}
    x = grid.centres
    R = grid.radius()
    R_disk = float(R[disk].max()) if disk.any() else 0.0
    if n == 0:
        return {"count": 0, "diameters_kpc": [], "centres_kpc": np.zeros((0, 2)),
                "area_fraction": 0.0, "disk_radius_kpc": R_disk,
                "labels": np.zeros(N.shape, np.int64), **settings}
    # a set that touches a pixel outside the disk (or the map's border) is open
    outside = np.pad(~disk, 1, constant_values=True)
    near_out = ndimage.binary_dilation(outside)[1:-1, 1:-1]
    open_ = np.zeros(n + 1, bool)
    open_[np.unique(lab[near_out & (lab > 0)])] = True
    area = ndimage.sum_labels(np.ones_like(N), lab, np.arange(1, n + 1)) * grid.pixel ** 2
    D = 2.0 * np.sqrt(area / np.pi)
    keep = ~open_[1:] & (D >= dmin)
    ids = np.arange(1, n + 1)[keep]
    cm = np.array(ndimage.center_of_mass(np.ones_like(N), lab, ids)).reshape(-1, 2)
    centres = x[0] + cm * grid.pixel
    order = np.argsort(-D[keep])
    new = np.zeros(n + 1, np.int64)
    new[ids[order]] = np.arange(1, ids.size + 1)
    return {"count": int(ids.size), "diameters_kpc": [float(d) for d in D[keep][order]],
            "centres_kpc": centres[order], "area_fraction":
            float(area[keep].sum() / (disk.sum() * grid.pixel ** 2)),
            "disk_radius_kpc": R_disk, "labels": new[lab], **settings}
