"""Individual (block) time steps on an integer time line.

Every particle i steps with dt_i = dt_max / 2^L_i, its level L_i in [0, max_level]
(GADGET-2's and SWIFT's power-of-two hierarchy). Times are integer ticks of
tick = dt_max / 2^max_level counted from t = 0, so t = ti * tick is the same float whatever
the history (a restart lands on exactly the same times), and steps are aligned: a step of
level L begins and ends on multiples of 2^(max_level - L) ticks. At every multiple of dt_max all
particles end their steps together (a synchronisation point).

Level rules (the Simulation asks for them at the end of each particle's step):

- a particle takes the level its own limits give, L = ceil(log2(dt_max / dt_wanted));
- it may move to a shorter step at once, to a longer one only by one level at a time and only
  where the time line is synchronised for the longer step (ti a multiple of it);
- time-step limiter (Saitoh & Makino 2009, ApJ 697, L99): no gas particle's step may exceed
  ``limiter`` (default 4) times a neighbour's; a particle whose neighbour takes a short step is
  woken at once: its running step is cut to end at the next boundary of the allowed level.
  A woken particle received an opening kick a dt_open / 2 for a step it will not finish, so
  its closing kick adds a (dt_step - dt_open) / 2 with the old acceleration (``dt_open``).

Units: those of dt_max (the simulation's time unit).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _raise_to_neighbours(I, J, level, gap, max_passes):
    """level_i = max(level_i, level_j - gap) over the pairs (i, j), both ways, until nothing
    changes (a level only rises, so this ends; at most max_passes sweeps). In place."""
    for _ in range(max_passes):
        changed = False
        for p in range(I.size):
            i, j = I[p], J[p]
            if level[j] - gap > level[i]:
                level[i] = level[j] - gap
                changed = True
            if level[i] - gap > level[j]:
                level[j] = level[i] - gap
                changed = True
        if not changed:
            break


class BlockTimeline:
    """Levels and step boundaries of n particles (see module docstring)."""

    def __init__(self, n: int, dt_max: float, max_level: int = 30, limiter: float | None = 4.0,
                 ti: int = 0):
        if not (np.isfinite(dt_max) and dt_max > 0):
            raise ValueError(f"block time steps need a finite dt_max > 0; got {dt_max}")
        if not 1 <= max_level <= 52:
            raise ValueError(f"max_level must be in [1, 52]; got {max_level}")
        if limiter is not None and not limiter >= 2:
            raise ValueError(f"the time-step limiter factor must be >= 2 (or None: off); "
                             f"got {limiter}")
        self.dt_max = float(dt_max)
        self.max_level = int(max_level)
        self.tick = self.dt_max / 2.0 ** self.max_level
        # allowed level gap to a neighbour: step ratio <= limiter
        self.gap = None if limiter is None else int(np.floor(np.log2(limiter) + 1e-12))
        self.ti = int(ti)
        self.level = np.zeros(n, dtype=np.int64)
        self.ti_begin = np.full(n, self.ti, dtype=np.int64)
        self.ti_end = np.full(n, self.ti, dtype=np.int64)     # ended: new steps due
        self.dt_open = np.zeros(n)                            # 0: not opened yet
        self.updates = 0                                      # particle steps ended

    # ------------------------------------------------------------------ time line
    @property
    def t(self) -> float:
        return self.ti * self.tick

    def step_ticks(self, level) -> np.ndarray:
        return np.left_shift(np.int64(1), self.max_level - np.asarray(level, dtype=np.int64))

    def synchronised(self) -> bool:
        """Every particle has just ended a step (and begun its next): a time at which the
        state is that of a global step (all kicks closed), where energy and momentum are
        measured and snapshots are written."""
        return bool((self.ti_begin == self.ti).all())

    # ------------------------------------------------------------------ a substep
    def to_open(self) -> np.ndarray:
        """Particles whose new step has not had its opening kick; returns their indices and
        sets dt_open to their step length."""
        idx = np.flatnonzero(self.dt_open == 0.0)
        self.dt_open[idx] = (self.ti_end[idx] - self.ti_begin[idx]) * self.tick
        return idx

    def advance(self) -> float:
        """Move the time line to the next step end; returns the drift length."""
        ti_next = int(self.ti_end.min())
        dt = (ti_next - self.ti) * self.tick
        self.ti = ti_next
        return dt

    def ending(self):
        """(indices, step lengths, opening-kick lengths, elapsed times) of the particles whose
        steps end now, and the elapsed time of every particle since its step began."""
        idx = np.flatnonzero(self.ti_end == self.ti)
        dt_step = (self.ti - self.ti_begin[idx]) * self.tick
        self.updates += idx.size
        return idx, dt_step, self.dt_open[idx].copy()

    def elapsed(self) -> np.ndarray:
        """Time since each particle's step began."""
        return (self.ti - self.ti_begin) * self.tick

    # ------------------------------------------------------------------ new levels
    def wanted_levels(self, dt_wanted) -> np.ndarray:
        """L = ceil(log2(dt_max / dt)) clipped at 0; above max_level where dt is too short."""
        dt = np.asarray(dt_wanted, dtype=np.float64)
        with np.errstate(divide="ignore"):
            L = np.ceil(np.log2(self.dt_max / np.minimum(dt, self.dt_max)) - 1e-12)
        return np.maximum(L, 0).astype(np.int64)

    def assign(self, idx, dt_wanted, pairs=None) -> np.ndarray:
        """New steps for the particles ``idx`` that have just ended theirs (at self.ti), from
        their wanted steps, the level rules and the limiter over ``pairs`` ((i, j) index
        arrays of neighbouring gas particles). Returns the indices of woken particles.
        Raises ValueError (with the offending indices) where a wanted step is below
        dt_max / 2^max_level."""
        L = self.wanted_levels(dt_wanted)
        too_deep = L > self.max_level
        if too_deep.any():
            raise ValueError(f"particles {idx[too_deep][:8].tolist()} want steps below "
                             f"dt_max / 2^{self.max_level} = {self.tick:.3e}")
        old = self.level[idx]
        # longer steps: one level at a time, and only where the time line allows it
        up = L < old
        L[up] = old[up] - 1
        misaligned = up & (self.ti % self.step_ticks(L) != 0)
        L[misaligned] = old[misaligned]
        level = self.level.copy()
        level[idx] = L
        woken = np.empty(0, dtype=np.int64)
        if pairs is not None and self.gap is not None and len(pairs[0]):
            level, woken = self._limit(idx, level, *pairs)
        self.level = level
        self.ti_begin[idx] = self.ti
        self.ti_end[idx] = self.ti + self.step_ticks(level[idx])
        self.dt_open[idx] = 0.0
        if woken.size:
            self._cut(woken)
        return woken

    def _cut(self, idx):
        """The running steps of ``idx`` end at the next boundary of their (new) levels."""
        s = self.step_ticks(self.level[idx])
        self.ti_end[idx] = np.minimum(self.ti_end[idx], (self.ti // s + 1) * s)

    def wake(self, idx, dt_wanted) -> np.ndarray:
        """Particles ``idx`` must not step longer than ``dt_wanted`` from now on (an effect
        changed them: a supernova heated or kicked them). Each whose level is too shallow
        moves to the level of dt_wanted and its running step (or the one just begun) ends at
        the next boundary of that level, as the limiter wakes particles. Returns the
        indices that moved."""
        idx = np.asarray(idx, dtype=np.int64)
        L = np.minimum(self.wanted_levels(np.broadcast_to(dt_wanted, idx.shape)),
                       self.max_level)
        deeper = L > self.level[idx]
        moved = idx[deeper]
        if moved.size:
            self.level[moved] = L[deeper]
            self._cut(moved)
        return moved

    def _limit(self, idx, level, I, J):
        """Saitoh-Makino: level_i >= level_j - gap for every neighbour pair. The particles
        that are starting a step (idx) can take any level; running ones can only be woken
        (moved to a shorter step)."""
        starting = np.zeros(level.size, dtype=bool)
        starting[idx] = True
        running_old = level.copy()
        level = level.copy()
        _raise_to_neighbours(np.ascontiguousarray(I, dtype=np.int64),
                             np.ascontiguousarray(J, dtype=np.int64), level, self.gap,
                             self.max_level + 1)
        woken = np.flatnonzero(~starting & (level > running_old))
        return level, woken

    # ------------------------------------------------------------------ restart
    def state(self) -> dict:
        """What a synchronisation point needs to continue bit for bit."""
        if not self.synchronised():
            raise ValueError("block time line state is only saved at synchronisation points")
        return {"ti": self.ti, "updates": self.updates, "max_level": self.max_level,
                "dt_max": self.dt_max}

    def restore(self, state: dict, level: np.ndarray, ti_end: np.ndarray):
        self.ti = int(state["ti"])
        self.updates = int(state["updates"])
        self.level = np.asarray(level, dtype=np.int64).copy()
        self.ti_end = np.asarray(ti_end, dtype=np.int64).copy()
        self.ti_begin = np.full(self.level.size, self.ti, dtype=np.int64)
        self.dt_open = np.zeros(self.level.size)


class TreeSchedule:
    """When a tree kept between block substeps (gravity's, the FUV field's star tree, the SPH
    density's) is built anew rather than refreshed at the drifted positions: where every
    target is active (each global step and synchronisation point), on the call after that (a
    run resumed at a synchronisation point has no tree, so the straight run builds there too
    and the two stay identical bit for bit), where the caller's particles changed
    (``same`` False), and once the calls since the build have served more than
    ``fraction`` N targets (counted with repeats). So there are at most 1/fraction builds per
    N updates besides the two per synchronisation point, however small the active sets."""

    def __init__(self, fraction: float):
        self.fraction = float(fraction)
        self.since = 0.0           # targets served since the last build
        self.builds = 0
        self.refreshes = 0

    def build(self, n_targets: int, n: int, same: bool = True) -> bool:
        """True to build the tree for this call of n_targets of n, False to refresh it;
        counts the call."""
        new = not same or n_targets >= n or self.since + n_targets > self.fraction * n
        if new:
            self.builds += 1
            self.since = np.inf if n_targets >= n else 0.0
        else:
            self.refreshes += 1
            self.since += n_targets
        return new

