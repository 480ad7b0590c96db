"""Mutation check of the hydro core: do the default tests notice small, plausible bugs?

Each mutation below replaces one exact snippet of a core formula by a plausible bug (a
factor 0.98 or 0.5, a wrong sign, a swapped index, a missing term, a dropped minimum image)
and runs the tests expected to catch it. A mutation is *caught* if at least one of them fails.
The script

- checks first that every original snippet occurs exactly once (if the code changed, it stops
  with the mutation's id: update the snippet),
- runs the listed tests on the unmodified code (they must pass, else "caught" means nothing),
- applies one mutation at a time, runs its tests in a subprocess
  (``python -m pytest -x -q -p no:cacheprovider``), records caught / survived and the time,
- restores the file (always: try/finally, also on Ctrl-C and SIGTERM) with its original
  modification time, and checks ``git diff --quiet`` on it,
- prints a markdown table (the README's "Mutation check" table) and exits 1 if any mutant
  survived (2 if the code or the tests are not in the expected state).

Numba. The core's kernels are compiled with ``cache=True``. numba keys its on-disk cache on
the source file's (mtime, size), so the subprocesses use a dedicated cache directory
(``--cache-dir``; the developer's ``__pycache__`` caches are never touched) and each mutated
file gets a fresh, unique mtime: its kernels recompile. numba does not track calls across
files, though: if a jitted function of the mutated file is imported by jitted code in another
file (found by parsing the imports), that mutant runs with an empty cache directory of its own.
Python's own bytecode cache is switched off in the subprocesses (PYTHONDONTWRITEBYTECODE) so a
mutant never leaves a .pyc behind.

    python experiments/mutation_check.py            # all mutations (about 6 minutes)
    python experiments/mutation_check.py --list     # ids, formulas and catching tests
    python experiments/mutation_check.py --only visc-heat --only cool-rate
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("dtfe", "sph", "hydro")

CORE = "tests/test_hydro_core.py::"
VALID = "tests/test_hydro_validation.py::"
RUNS = "tests/test_scenes_runs.py::"
FB = "tests/test_feedback.py::"
H2 = "tests/test_h2.py::"


@dataclass(frozen=True)
class Mutation:
    id: str
    file: str          # relative to the repository root
    formula: str       # what the snippet computes
    original: str      # exact text, must occur once in the file
    mutated: str
    tests: tuple       # pytest node ids expected to catch it (any one failing is enough)
    bug: str           # the deliberate error, for the table


M = Mutation
MUTATIONS = [
    # --- the equation of motion (hydro/forces.py, hydro/jacobian.py) ------------------------
    M("eom-mass", "hydro/forces.py", "EOM sum a_i = -(1/m_i) sum_j m_j P_j/rho_j^2 drho_j/dx_i",
      "jacobian.transpose_dot(mass * P / rho**2)", "jacobian.transpose_dot(P / rho**2)",
      (CORE + "test_generic_eom_with_sph_jacobian_is_springel_hernquist",), "m_j dropped"),
    M("eom-index", "hydro/jacobian.py", "EOM sum: transpose product sum_j w_j drho_j/dx_i",
      "out[i, d] += wj * vec[k, d]", "out[i, d] += w[i] * vec[k, d]",
      (CORE + "test_generic_eom_with_sph_jacobian_is_springel_hernquist",), "w_i for w_j"),
    M("eom-index-active", "hydro/jacobian.py", "block substep: inactive rows' entries "
      "sum_j w_j drho_j/dx_i", "out[i, d] += w[rows[k]] * vec[k, d]",
      "out[i, d] += w[i] * vec[k, d]",
      ("tests/test_block_steps.py::test_active_substep_forces_equal_the_full_forces",),
      "w_i for w_j"),
    # --- the SPH Jacobian (hydro/estimators/sph_estimator.py) and grad-h (sph/density.py) ---
    M("sph-jac-h", "hydro/estimators/sph_estimator.py", "SPH Jacobian f_a m_b grad_b W(r_ab, h_a)",
      "c = -f[a] * mass[b] * kernel_dr(r[k], h[a], ndim) / r[k]",
      "c = -f[a] * mass[b] * kernel_dr(r[k], h[b], ndim) / r[k]",
      (CORE + "test_generic_eom_with_sph_jacobian_is_springel_hernquist",), "h_b for h_a"),
    M("sph-jac-f", "hydro/estimators/sph_estimator.py", "SPH Jacobian f_a m_b grad_b W(r_ab, h_a)",
      "c = -f[a] * mass[b] * kernel_dr(r[k], h[a], ndim) / r[k]",
      "c = -f[b] * mass[b] * kernel_dr(r[k], h[a], ndim) / r[k]",
      (CORE + "test_generic_eom_with_sph_jacobian_is_springel_hernquist",), "f_b for f_a"),
    M("sph-jac-diag", "hydro/estimators/sph_estimator.py",
      "SPH Jacobian diagonal drho_a/dx_a = -sum_b drho_a/dx_b",
      "diag[d] -= c * dx[k, d]", "diag[d] += c * dx[k, d]",
      (CORE + "test_jacobian_rows_sum_to_zero",), "wrong sign"),
    M("gradh-floor", "sph/density.py", "grad-h factor f = 1/(1 + h/(D (rho + rho_floor)) drho/dh)",
      "f = 1.0 / (1.0 + hs / (ndim * (rhos + rho_floor)) * drhos)",
      "f = 1.0 / (1.0 + hs / (ndim * rhos) * drhos)",
      (CORE + "test_sph_jacobian_matches_finite_differences",
       "tests/test_sph_smoothing.py::test_f_matches_finite_difference_derivative"),
      "rho_floor dropped"),
    M("sph-own-mass", "sph/density.py", "h constraint c_D (2h_i)^D rho_i = N_nb m_i (own form)",
      "Mr_rows = m[t.row_orig] * float(n_neighbours)",
      "Mr_rows = np.full(n, m.mean()) * float(n_neighbours)",
      ("tests/test_sph_unequal_masses.py::test_own_form_is_accurate_on_a_two_mass_medium",),
      "m_bar for m_i"),
    M("gradh-cap", "sph/density.py", "grad-h factor f = 1 where h is capped",
      "f[st == smoothing.CAPPED] = 1.0", "f[st == smoothing.CAPPED] *= 1.0",
      (VALID + "test_dense_blob_in_pressure_equilibrium[sph-viscosity0-None]",),
      "reset dropped"),
    # --- the DTFE Jacobian and pairs (hydro/estimators/dtfe_estimator.py) --------------------
    M("dtfe-jac-coef", "hydro/estimators/dtfe_estimator.py",
      "DTFE Jacobian -(rho_j^2/((D+1) m_j)) dW_j/dx_i",
      "coef = -rho**2 / (D1 * mass)", "coef = -rho**2 / (D * mass)",
      (CORE + "test_dtfe_jacobian_matches_finite_differences",), "D for D+1"),
    M("dtfe-jac-degenerate", "hydro/estimators/dtfe_estimator.py",
      "DTFE Jacobian in degenerate cells, weight (D+1)/k_P",
      "np.repeat(D1 / kP[plab], reps)", "np.repeat(D / kP[plab], reps)",
      (CORE + "test_lattice_start_runs_with_dtfe",), "D for D+1"),
    M("dtfe-pair-image", "hydro/estimators/dtfe_estimator.py",
      "DTFE viscosity pairs: minimum-image separation",
      "dx -= box[d] * np.rint(dx / box[d])", "dx -= box[d] * np.floor(dx / box[d])",
      (CORE + "test_viscosity_pairs_are_minimum_image_and_central[dtfe]",), "floor for rint"),
    M("dtfe-pair-sign", "hydro/estimators/dtfe_estimator.py",
      "DTFE pair vector B_ij = -abs(A_ij . e_ij) e_ij", "mag = -abs(proj)", "mag = abs(proj)",
      (CORE + "test_viscosity_pairs_are_minimum_image_and_central[dtfe]",), "wrong sign"),
    # --- artificial viscosity (hydro/forces.py, SPH pair vector) ----------------------------
    M("visc-heat", "hydro/forces.py", "viscous heating du_i/dt = sum_j Pi_ij v_ij.B_ij / (2 m_i)",
      "heat = 0.5 * Pi * vb", "heat = 0.49 * Pi * vb",
      (CORE + "test_viscosity_converts_kinetic_to_thermal_energy",), "0.49 for 1/2"),
    M("visc-hbar", "hydro/forces.py", "viscosity mu_ij with hbar = (h_i + h_j)/2",
      "hb = 0.5 * (h[i] + h[j])", "hb = h[i]",
      (CORE + "test_viscosity_matches_direct_evaluation",), "h_i for hbar"),
    M("visc-beta", "hydro/forces.py", "viscosity Pi_ij = (-alpha mu cbar + beta mu^2)/rhobar",
      "Pi = (-alpha * mu * 0.5 * (c[i] + c[j]) + beta * mu * mu)",
      "Pi = (-alpha * mu * 0.5 * (c[i] + c[j]) - beta * mu * mu)",
      (CORE + "test_viscosity_matches_direct_evaluation",), "wrong sign of beta term"),
    M("visc-newton3", "hydro/forces.py", "viscous acceleration a_j += Pi_ij B_ij / m_j",
      "acc[j, d] += f / mass[j]", "acc[j, d] += f / mass[i]",
      (CORE + "test_momentum_conserved_over_100_steps[sph-512]",), "m_i for m_j"),
    M("visc-vsig", "hydro/forces.py", "signal velocity c_i + c_j - 3 min(0, v_ij.e_ij)",
      "vs = c[i] + c[j] - 3.0 * min(w, 0.0)", "vs = c[i] + c[j] - 3.0 * max(w, 0.0)",
      (CORE + "test_viscosity_matches_direct_evaluation",), "max for min"),
    M("visc-entropy", "hydro/forces.py", "entropy rate dA/dt = (gamma-1) rho^(1-gamma) du/dt",
      "dAdt = (gamma - 1.0) * dudt / rho ** (gamma - 1.0)",
      "dAdt = (gamma - 1.0) * dudt / rho ** gamma",
      (CORE + "test_viscosity_converts_kinetic_to_thermal_energy",), "rho^-gamma"),
    M("sph-pair-vector", "hydro/estimators/sph_estimator.py",
      "SPH pair vector B_ij = m_i m_j grad_i Wbar_ij",
      "0.5 * (kernel_dr(r[p], h[i], ndim) + kernel_dr(r[p], h[j], ndim))",
      "0.5 * (kernel_dr(r[p], h[i], ndim) + kernel_dr(r[p], h[i], ndim))",
      (CORE + "test_viscosity_matches_direct_evaluation",), "h_i for h_j"),
    # --- the time step (hydro/simulation.py) ------------------------------------------------
    M("kick", "hydro/simulation.py", "first half kick v += a dt/2",
      "p.vel += 0.5 * dt * a_old", "p.vel += dt * a_old",
      (CORE + "test_sph_energy_conserved_to_second_order_without_viscosity",), "full kick"),
    M("kick-entropy", "hydro/simulation.py", "first half kick A += (dA/dt) dt/2",
      "p.vel += 0.5 * dt * a_old\n            p.entropy[:ng] += 0.5 * dt * self.forces.dAdt",
      "p.vel += 0.5 * dt * a_old\n            p.entropy[:ng] += 0.0 * dt * self.forces.dAdt",
      (CORE + "test_viscosity_converts_kinetic_to_thermal_energy",), "entropy kick dropped"),
    M("force-entropy", "hydro/simulation.py", "forces at the predicted entropy A + (dA/dt) dt/2",
      "entropy_pred=p.entropy[:ng] + 0.5 * dt * self.forces.dAdt)",
      "entropy_pred=p.entropy[:ng] + 0.0 * dt * self.forces.dAdt)",
      ("tests/test_gravity_effects.py::test_evrard_collapse_conserves_energy_small",),
      "entropy of the step's start"),
    M("drift", "hydro/simulation.py", "drift x += v dt with the kicked velocity",
      "p.pos += dt * p.vel", "p.pos += dt * (p.vel - 0.5 * dt * a_old)",
      (CORE + "test_sph_energy_conserved_to_second_order_without_viscosity",),
      "drift with the old velocity"),
    M("wrap-box", "hydro/simulation.py", "periodic wrap x mod L per dimension",
      "np.mod(p.pos, self.box, out=p.pos)", "np.mod(p.pos, self.box[0], out=p.pos)",
      (CORE + "test_drift_wraps_into_the_box",), "L_x for every side"),
    M("wrap-edge", "hydro/simulation.py", "periodic wrap: x mod L rounded up to L goes to 0",
      "p.pos[p.pos >= self.box] = 0.0", "p.pos[p.pos > self.box] = 0.0",
      (CORE + "test_drift_wraps_into_the_box",), "> for >="),
    M("flip-exponent", "hydro/simulation.py",
      "flip correction A *= (rho_pred/rho_new)^(gamma-1)",
      "p.entropy[:ng] *= np.exp((self.gamma - 1.0) * (ln_rho_pred - np.log(self.dens.rho)))",
      "p.entropy[:ng] *= np.exp(self.gamma * (ln_rho_pred - np.log(self.dens.rho)))",
      (CORE + "test_flip_correction_keeps_dtfe_energy",), "gamma for gamma-1"),
    M("flip-trapezoid", "hydro/simulation.py",
      "flip correction ln rho_pred = ln rho_old + dt <drho/dt / rho> (trapezoid)",
      "ln_rho_pred = np.log(old.rho) + 0.5 * dt * old.jacobian.dot(p.vel[:ng]) / old.rho",
      "ln_rho_pred = np.log(old.rho) + 1.0 * dt * old.jacobian.dot(p.vel[:ng]) / old.rho",
      (CORE + "test_flip_correction_keeps_dtfe_energy",), "full weight on the old rate"),
    # --- cooling (hydro/effects/cooling.py, hydro/ism/integrate.py) -------------------------
    M("cool-rate", "hydro/effects/cooling.py", "cooling update over the step dt (code -> s)",
      'dt_s = sim.units.to_cgs(dt, "time")', 'dt_s = 0.5 * sim.units.to_cgs(dt, "time")',
      (RUNS + "test_cooling_scene_cools",), "half the rate"),
    M("cool-entropy", "hydro/effects/cooling.py", "cooling update A = (gamma-1) u1 / rho^(gamma-1)",
      "p.entropy[g] = entropy_from_energy(u1_code, sim.dens.rho[g], sim.gamma)",
      "p.entropy[g] = entropy_from_energy(u1_code, sim.dens.rho[g] * 0.98, sim.gamma)",
      (RUNS + "test_cooling_scene_cools",), "rho off by 2 %"),
    M("ism-implicit", "hydro/ism/integrate.py", "backward Euler u1 = u0 + dt (Gamma - Lambda)/rho",
      "c = dt / density_point(s[0], s[2], p)", "c = 0.5 * dt / density_point(s[0], s[2], p)",
      ("tests/test_ism_integrate.py::test_small_dt_matches_explicit[0.3-10000.0]",),
      "half the rate"),
    # --- snapshots and resume (hydro/snapshot.py, hydro/run.py) -----------------------------
    M("snap-write", "hydro/snapshot.py", "snapshot write: Velocities",
      'g["Velocities"] = particles.vel[sel]',
      'g["Velocities"] = particles.vel[sel].astype(np.float32)',
      (RUNS + "test_snapshot_round_trip_is_exact",), "single precision"),
    M("snap-read", "hydro/snapshot.py", "snapshot read: time",
      'self.time = float(h["Time"])', 'self.time = float(np.float32(h["Time"]))',
      (RUNS + "test_snapshot_round_trip_is_exact",), "single precision"),
    M("snap-read-field", "hydro/snapshot.py", "snapshot read: per-particle fields of all types",
      "fields[name] = np.concatenate([p[6][name] for p in self._parts])",
      "fields[name] = self._parts[0][6][name]",
      (RUNS + "test_snapshot_round_trip_is_exact",), "gas part only"),
    M("resume-rng", "hydro/run.py", "resume: the random generator's state",
      'sim.rng.bit_generator.state = snap.state["RNG"]',
      "sim.rng = np.random.default_rng(sim.seed)",
      (RUNS + "test_resume_restores_the_run_state",), "re-seeded instead of restored"),
    M("resume-step", "hydro/run.py", "resume: the step count",
      'sim.step_count = int(snap.state["Step"])', 'sim.step_count = int(snap.state["Step"]) + 1',
      (RUNS + "test_resume_restores_the_run_state",), "off by one"),
    M("resume-rates", "hydro/run.py", "resume: the entropy rates of the last step",
      'dAdt=snap.gas("EntropyRate")', "dAdt=np.zeros(p.n)",
      (RUNS + "test_restart_is_bit_for_bit[sph]",), "zeroed"),
    # --- block time steps (hydro/blocks.py, hydro/simulation.py) ---------------------------
    M("block-wake-kick", "hydro/simulation.py", "closing kick of a woken particle returns the "
      "unused opening kick a (dt_step - dt_open)/2",
      "(0.5 * (dt_step - dt_open))[:, None] * a_old[idx]",
      "(0.0 * (dt_step - dt_open))[:, None] * a_old[idx]",
      ("tests/test_block_steps.py::test_woken_particles_keep_the_kick_consistent",), "term dropped"),
    M("block-limiter-gap", "hydro/blocks.py", "limiter: step ratio <= limiter, gap = log2(4) = 2",
      "int(np.floor(np.log2(limiter) + 1e-12))", "int(np.floor(np.log2(limiter) + 1e-12)) + 1",
      ("tests/test_block_steps.py::test_limiter_wakes_a_neighbour_with_a_long_step",),
      "allows 8x instead of 4x"),
    M("block-predict", "hydro/simulation.py", "predicted velocity v + a (elapsed - dt_open/2)",
      "lag = blocks.elapsed() - 0.5 * blocks.dt_open", "lag = blocks.elapsed() - 1.0 * blocks.dt_open",
      ("tests/test_block_steps.py::test_block_steps_on_one_level_are_global_steps",),
      "wrong half step"),
    # --- supernova feedback (hydro/stars/feedback.py, sph/points.py, hydro/effects) ------
    M("fb-tree-ties", "sph/points.py", "star's neighbours: equal distances in index order",
      "so[a:e] = np.sort(so[a:e])", "so[a:e] = so[a:e]",
      (FB + "test_point_estimate_in_tree_orders_ties_by_index",), "ties in sort order"),
    M("uv-refresh-lum", "hydro/stars/fuv.py", "kept star tree: refreshed luminosities",
      "self.tree.refresh(stars, eps, mass=lum)", "self.tree.refresh(stars, eps)",
      ("tests/test_stars.py::test_refreshed_star_tree_against_direct",), "stale luminosities"),
    M("dtfe-restart-mask", "hydro/estimators/dtfe_estimator.py",
      "snapshot keeps the image mask the last tessellation started from",
      'return {"PeriodicImages": np.zeros_like(self._images) if used is None else used}',
      'return {"PeriodicImages": self._images}',
      (CORE + "test_dtfe_restart_fields_reproduce_the_hinted_tessellation",),
      "the next step's mask saved"),
    M("df-bound", "hydro/ic/disk_df.py", "stellar DF: radial energies truncated to bound orbits",
      "e = -np.log1p(u_E * np.expm1(-e_max))", "e = -np.log1p(-u_E)",
      ("tests/test_disk_df.py::test_hot_centre_draws_only_bound_orbits",), "untruncated"),
    M("balsara-pair", "hydro/forces.py", "Balsara switch: pair factor (f_i + f_j)/2",
      "Pi *= 0.5 * (fsw[i] + fsw[j])", "Pi *= fsw[i]",
      (CORE + "test_viscosity_matches_direct_evaluation",), "one end's factor"),
    M("balsara-abs", "hydro/forces.py", "Balsara switch: |div v|",
      "div = np.abs(np.trace(G, axis1=1, axis2=2))", "div = np.trace(G, axis1=1, axis2=2)",
      ("tests/test_balsara.py",), "signed divergence"),
    M("dtfe-local-margin", "dtfe/periodic.py", "emptiness check: margins under the footprint",
      "u0 = (cen[s, a] - r) / box[a] * nprobe - 1e-9", "u0 = cen[s, a] / box[a] * nprobe - 1e-9",
      ("tests/test_dtfe.py::test_local_margin_rule_checks_what_the_footprint_needs",),
      "footprint from the centre"),
    M("sph-refit-boxes", "sph/tree.py", "refit: node boxes tight at the new positions",
      "    center, half = _node_boxes(pos, tree.perm, tree.start, tree.end, tree.child)\n"
      "    return tree._replace(pos=pos, center=center, half=half)",
      "    return tree._replace(pos=pos)",
      ("tests/test_sph_active.py::test_reused_tree_gives_the_new_trees_results",),
      "boxes of the build kept"),
    M("step-limits-subset", "hydro/effects/gravity.py", "stars' step limits of a subset",
      "            rows = np.flatnonzero(idx >= ng)\n            dt, c = np.full(len(idx), "
      "np.inf), idx[rows]",
      "            rows = np.flatnonzero(idx >= ng)\n            dt, c = np.full(len(idx), "
      "np.inf), rows",
      ("tests/test_galaxy_run.py::test_step_limits_of_a_subset_equal_the_full_calls",),
      "positions in idx taken for particle indices"),
    M("grav-direct-below", "hydro/effects/gravity.py", "direct sums for <= direct_below active",
      "few = targets is not None and targets.size <= self.params[\"direct_below\"]",
      "few = targets is not None and targets.size < self.params[\"direct_below\"]",
      ("tests/test_gravity_effects.py::test_substeps_with_few_active_particles_sum_directly",),
      "< for <="),
    M("halo-floor", "hydro/effects/gravity.py", "halo limit: period at max(r, eps_i)",
      "            inner = r < eps\n", "            inner = r < 0.5 * eps\n",
      ("tests/test_gravity_effects.py::"
       "test_halo_step_limit_is_the_orbit_period_at_least_at_the_softening",),
      "floor at eps/2"),
    M("breath-lag", "hydro/analysis/vertical.py", "corr(a[i], b[i + k])",
      "        x, y = (a[:n - k], b[k:]) if k >= 0 else (a[-k:], b[:n + k])",
      "        x, y = (a[k:], b[:n - k]) if k >= 0 else (a[:n + k], b[-k:])",
      ("tests/test_analysis.py::test_lag_correlation_finds_the_shift_and_its_sign",),
      "lag sign swapped"),
    M("pp-work-opening", "hydro/effects/feedback.py", "the correction's opening-kick work dropped",
      "        self.injected += float((w[g, 0] * dt + w[g, 1] * dt * dt).sum())",
      "        pass",
      ("tests/test_feedback.py::test_moving_pp_and_its_correction_are_in_the_budget",),
      "half the work"),
    M("pp-work-predicted", "hydro/effects/feedback.py", "the correction's work at the predicted velocity",
      "        m, v, a = p.mass[g], p.vel[g], sim.acc[g]",
      "        m, v, a = p.mass[g], sim.vel_forces[g], 0.0 * sim.acc[g]",
      ("tests/test_feedback.py::test_moving_pp_and_its_correction_are_in_the_budget",),
      "the old bookkeeping"),
    M("pp-work-endpoint", "hydro/effects/feedback.py", "the moving PP's work over the ending step",
      "        self.injected += 0.5 * float((rate_g * dt_g).sum())\n"
      "        p.add_field(\"PPOpeningWork\", 0.0, shape=(2,))[g, 0] += 0.5 * rate_g",
      "        self.injected += float((rate_g * dt_g).sum())",
      ("tests/test_feedback.py::test_moving_pp_and_its_correction_are_in_the_budget",),
      "right-endpoint rule"),
    M("pp-raise-late", "hydro/effects/feedback.py", "a raise of A_PP acts on the opening kick",
      "        sim.acc[g] += a_g",
      "        pass",
      ("tests/test_feedback.py::test_pp_raise_acts_on_the_opening_kick",),
      "the old order"),
    M("lmc-kpc-range", "hydro/analysis/maps.py", "the LMC's kpc scales are 0.2-1 kpc",
      '"break_pc": (100.0, 200.0), "kpc_scales_k": (1.0, 5.0),',
      '"break_pc": (100.0, 200.0), "kpc_scales_k": (1.0, 10.0),',
      ("tests/test_analysis.py::test_power_slopes_separate_the_lmc_kpc_scales_from_a_steeper_tail",),
      "kpc-scale fit over the seed's whole range"),
    M("resume-start", "hydro/run.py", "a resumed run is built on the snapshot's particles",
      "            start = self._resume_start(snap)", "            start = None",
      ("tests/test_galaxy_run.py::test_dwarf_small_resumes_bit_for_bit",),
      "the scene's IC built on resume"),
    M("fb-tree-dist", "sph/points.py", "star's neighbours: distances from the ball search",
      "out_d[q, c] = np.sqrt(sd[c])", "out_d[q, c] = sd[c]",
      (FB + "test_point_estimate_in_the_density_tree_is_estimate_at",), "squared distances"),
    M("fb-kf-momentum", "hydro/stars/feedback.py", "KF: kicks' momentum removed, dv -= P W/rho",
      "out[k, c] -= P[c] * w[k] / rho[p]", "out[k, c] -= 0.0 * P[c] * w[k] / rho[p]",
      (FB + "test_kinetic_kicks_carry_exactly_the_energy_and_no_momentum",), "no correction"),
    M("fb-pp-f", "hydro/stars/feedback.py", "PP force -f A rho^(gamma-2) grad W",
      "coef = est.f * np.asarray(A, dtype=np.float64) * est.rho ** (gamma - 2.0)",
      "coef = np.asarray(A, dtype=np.float64) * est.rho ** (gamma - 2.0)",
      (FB + "test_pressure_particle_force_is_the_gradient_of_its_energy",), "f_PP dropped"),
    M("fb-pp-sign", "hydro/stars/feedback.py", "PP force -f A rho^(gamma-2) grad W",
      "s = np.where(est.r > 0, -coef[own] * dwdr / est.r, 0.0)",
      "s = np.where(est.r > 0, coef[own] * dwdr / est.r, 0.0)",
      (FB + "test_pressure_particle_force_is_the_gradient_of_its_energy",), "wrong sign"),
    M("fb-sp-entropy", "hydro/stars/feedback.py", "SP: Delta A = (gamma-1) E/(m rho^(gamma-1))",
      "return (gamma - 1.0) * np.asarray(energy) / (np.asarray(mass)",
      "return gamma * np.asarray(energy) / (np.asarray(mass)",
      (FB + "test_thermal_and_pp_entropies_hold_the_energy",), "gamma for gamma - 1"),
    M("fb-corr-dt", "hydro/stars/feedback.py", "momentum correction a_i = P W_i/(rho_e dt_i)",
      "s = np.where(ok & (rho_e[own] > 0), w / (rho_e[own] * dt), 0.0)",
      "s = np.where(ok & (rho_e[own] > 0), w / rho_e[own], 0.0)",
      (FB + "test_momentum_corrections_give_back_the_momentum",), "dt_i dropped"),
    M("fb-booking", "hydro/effects/feedback.py", "energy monitor: injected += the energy given",
      "self.injected += float(dE.sum())", "self.injected += 0.98 * float(dE.sum())",
      (FB + "test_sedov_feedback_conserves_energy_and_finds_the_shock",), "factor 0.98"),
    M("pt-gradh", "sph/points.py", "grad-h factor at a point f = 1/(1 + h/(D rho) drho/dh)",
      "f = np.where(capped, 1.0, 1.0 / (1.0 + h * drho / (ndim * rho)))",
      "f = np.where(capped, 1.0, 1.0 / (1.0 + h * drho / rho))",
      (FB + "test_point_estimate_matches_brute_force",), "D dropped"),
    M("block-wake", "hydro/blocks.py", "wake: particles move to the deeper level",
      "deeper = L > self.level[idx]", "deeper = L < self.level[idx]",
      (FB + "test_block_wake_cuts_running_and_new_steps",), "wrong comparison"),
    M("wake-entropy", "hydro/simulation.py", "woken particle gives back its unused entropy kick",
      "p.entropy[g] += 0.5 * (dt_step[gs] - dt_open[gs]) * self.forces.dAdt[g]",
      "p.entropy[g] += 0.5 * (dt_open[gs] - dt_step[gs]) * self.forces.dAdt[g]",
      (FB + "test_woken_particle_keeps_the_entropy_integral",), "wrong sign"),
    # --- sub-grid H2 (hydro/ism/h2.py) -------------------------------------------------------
    M("h2-sticking", "hydro/ism/h2.py", "sticking S_H = (1 + T/102 K)^-2 (eq. 6.1)",
      "return 1.0 / (1.0 + np.asarray(T, float) / T_STICK) ** 2",
      "return 1.0 / (1.0 + np.asarray(T, float) / T_STICK)",
      (H2 + "test_rates_give_the_seeds_printed_coefficients",), "power 1 for 2"),
    M("h2-collision-sign", "hydro/ism/h2.py", "collisional destruction f/(1-f) = m_o e^-t/tau "
      "(eq. 6.28)", "                m = fi / (1.0 - fi) * np.exp(-dt[i] * inv)",
      "                m = fi / (1.0 - fi) * np.exp(-0.5 * dt[i] * inv)",
      (H2 + "test_collisional_destruction_is_eq_6_28_with_its_sign_corrected",), "half rate"),
    M("h2-photo", "hydro/ism/h2.py", "photodestruction A = ln(e^A + 2 G0 k0 Phi dt) (eq. 6.20)",
      "            A = A + np.log1p(2.0 * G0[i] * K0 * phi * dt[i] * np.exp(-A))",
      "            A = A + np.log1p(G0[i] * K0 * phi * dt[i] * np.exp(-A))",
      (H2 + "test_photodestruction_above_1000_K_is_eq_6_20",), "factor 2 dropped"),
    M("h2-logotropic", "hydro/ism/h2.py", "logotropic formation term A_o (e^(A/A_o) - 1) "
      "(eq. 6.22)", "    return e - A_o * np.expm1(x), e + np.exp(x)",
      "    return e - 0.98 * A_o * np.expm1(x), e + np.exp(x)",
      (H2 + "test_formation_limits_are_the_closed_forms",), "factor 0.98"),
    # --- H2 cooling (hydro/ism/cooling.py, hydro/effects/cooling.py) ------------------------
    M("h2cool-abundance", "hydro/effects/cooling.py", "x_H2 = n_H2/n_H = f_H2 / 2",
      "        return 0.5 * f[:sim.n_gas][sel]", "        return f[:sim.n_gas][sel]",
      ("tests/test_h2_cooling.py::test_cooling_effect_passes_half_the_h2_fraction",),
      "mass fraction for abundance"),
    M("h2cool-density", "hydro/ism/cooling.py", "L_H2 linear in n_H between density nodes",
      "    return a + wn * (b - a)", "    return a + 0.98 * wn * (b - a)",
      ("tests/test_h2_cooling.py::test_table_nodes_are_the_file_and_the_interpolation_is_fis",),
      "factor 0.98"),
    # --- this stop: eq. 6.31's dispersion, HI holes, the TetGen hull ------------------------
    M("h2-dispersion-self", "hydro/effects/h2.py", "eq. 6.31 includes the self term i = j",
      "        s0[j] += w_self[k]\n", "        s0[j] += 0.0 * w_self[k]\n",
      ("tests/test_h2_effect.py::test_sph_dispersion_is_the_direct_sum_of_eq_6_31",),
      "self term dropped from the weights"),
    M("holes-diameter", "hydro/analysis/holes.py", "hole size D = 2 sqrt(A / pi)",
      "    D = 2.0 * np.sqrt(area / np.pi)", "    D = 2.0 * np.sqrt(area / 3.0)",
      ("tests/test_analysis.py::test_holes_of_a_disk_with_punched_holes",), "pi as 3"),
    M("tetgen-hull", "dtfe/backends.py", "TetGen hull flags: Qhull's coplanar points added",
      "        return np.unique(np.concatenate([S[s][face], ch.vertices, ch.coplanar[:, 0]]))",
      "        return np.unique(np.concatenate([S[s][face], ch.vertices]))",
      ("tests/test_dtfe_tetgen.py::test_tetgen_open_and_rotated_lattices_are_exact",),
      "points on flat hull faces read as interior"),
    M("kh-compressibility", "hydro/analytic/kelvin_helmholtz.py",
      "KH growth rate: the pressure equation's gamma P_0",
      "                  [-1j * k * gamma * pressure * I, -gamma * pressure * D, adv]])",
      "                  [-1j * k * pressure * I, -pressure * D, adv]])",
      ("tests/test_kelvin_helmholtz.py::test_growth_rate_converged",), "P_0 for gamma P_0"),
    M("kh-mode-weight", "hydro/analytic/kelvin_helmholtz.py",
      "KH mode amplitude: the distance weight exp(-4 pi d)",
      "    w = weight * np.exp(-K_SEED * d)", "    w = weight * np.exp(-0.5 * K_SEED * d)",
      ("tests/test_kelvin_helmholtz.py::test_mode_amplitude_weights_the_distance_to_the_layer",),
      "half the decay"),
    M("bcc-centre", "hydro/ic/basic.py", "BCC lattice: the body centre at half a cell",
      "    return np.vstack([g + 0.25, g + 0.75]) * cell",
      "    return np.vstack([g + 0.25, g + 0.7]) * cell",
      ("tests/test_kelvin_helmholtz.py::test_bcc_lattice_geometry",),
      "centre off by 0.05 of a cell"),
    # --- units (hydro/units.py) -------------------------------------------------------------
    M("units-year", "hydro/units.py", "unit conversion: Julian year",
      "YR = 3.15576e7", "YR = 3.1536e7",
      ("tests/test_units.py::test_code_units_against_cgs_constants",), "365-day year"),
    M("units-msun", "hydro/units.py", "unit conversion: solar mass (G in code units)",
      "MSUN = 1.98841e33", "MSUN = 1.989e33",
      ("tests/test_units.py::test_code_units_against_cgs_constants",), "old value"),
    M("units-parse", "hydro/units.py", "unit parsing: powers in the denominator",
      "sign = 1 if k == 0 else -1", "sign = 1",
      ("tests/test_units.py::test_code_units_against_cgs_constants",), "km/s read as km s"),
]


# ------------------------------------------------------------------------------- numba
def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    return ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)


def _jitted_names(tree: ast.Module) -> set:
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for d in node.decorator_list:
                if "jit" in ast.unparse(d):
                    out.add(node.name)
    return out


def jit_imported_elsewhere(rel: str) -> list:
    """Files with jitted code that import the jitted functions (or the module) of ``rel``."""
    path = ROOT / rel
    src = path.read_text()
    if "jit" not in src:
        return []
    names = _jitted_names(ast.parse(src))
    mod = _module_name(path)
    pkg, base = mod.rpartition(".")[0], mod.rpartition(".")[2]
    users = []
    for other in sorted(p for d in PACKAGES for p in (ROOT / d).rglob("*.py")):
        if other == path:
            continue
        text = other.read_text()
        if "jit" not in text:
            continue
        omod = _module_name(other)
        opkg = omod if other.name == "__init__.py" else omod.rpartition(".")[0]
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = opkg.split(".")
                    parts = parts[:len(parts) - node.level + 1]
                    src_mod = ".".join(parts + ([node.module] if node.module else []))
                else:
                    src_mod = node.module or ""
                imported = {a.name for a in node.names}
                if (src_mod == mod and (imported & names or "*" in imported)) or \
                        (src_mod == pkg and base in imported):
                    users.append(str(other.relative_to(ROOT)))
            elif isinstance(node, ast.Import):
                if any(a.name == mod for a in node.names):
                    users.append(str(other.relative_to(ROOT)))
    return sorted(set(users))


# ------------------------------------------------------------------------------- running
class Interrupted(Exception):
    pass


def _on_sigterm(signum, frame):
    raise Interrupted(f"signal {signum}")


def run_pytest(tests, cache_dir, timeout):
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(cache_dir)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["COLUMNS"] = "400"             # pytest's short summary keeps the exception then
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    t0 = time.perf_counter()
    try:
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, "", time.perf_counter() - t0
    return r.returncode, r.stdout + r.stderr, time.perf_counter() - t0


def check_snippets(mutations):
    bad = []
    for m in mutations:
        text = (ROOT / m.file).read_text()
        k = text.count(m.original)
        if k != 1:
            bad.append(f"  {m.id}: the snippet occurs {k} times in {m.file}:\n    {m.original!r}")
        if m.original == m.mutated:
            bad.append(f"  {m.id}: the mutation changes nothing")
    if bad:
        print("mutation_check: the code no longer matches these mutations (update them):\n"
              + "\n".join(bad), file=sys.stderr)
        sys.exit(2)


def git_clean(rel) -> bool:
    return subprocess.run(["git", "diff", "--quiet", "--", rel], cwd=ROOT).returncode == 0


_used_mtimes = set()


def apply_and_run(m, cache_dir, timeout):
    path = ROOT / m.file
    original = path.read_bytes()
    st = os.stat(path)
    text = original.decode()
    fresh = jit_imported_elsewhere(m.file)
    try:
        path.write_bytes(text.replace(m.original, m.mutated).encode())
        # a unique mtime, whole seconds away from the original's: numba's cache stamp
        # (mtime, size) and Python's .pyc check (whole seconds) both see a new file
        ns = max(time.time_ns(), st.st_mtime_ns + 2_000_000_000)
        while ns in _used_mtimes or ns // 10**9 == st.st_mtime_ns // 10**9:
            ns += 1_000_000_000
        _used_mtimes.add(ns)
        os.utime(path, ns=(st.st_atime_ns, ns))
        if fresh:
            with tempfile.TemporaryDirectory(prefix="mutant-numba-") as d:
                rc, out, dt = run_pytest(m.tests, d, timeout)
        else:
            rc, out, dt = run_pytest(m.tests, cache_dir, timeout)
    finally:
        path.write_bytes(original)
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
        if not git_clean(m.file):
            print(f"mutation_check: {m.file} differs from git after restoring it (mutation "
                  f"{m.id}); check it by hand", file=sys.stderr)
            sys.exit(2)
    return rc, out, dt, fresh


def first_failure(out: str) -> tuple:
    """(node id, exception name) of the first failure in pytest's short summary (-ra)."""
    for line in out.splitlines():
        if line.startswith("FAILED ") or line.startswith("ERROR "):
            node, _, why = line.split(" ", 1)[1].partition(" - ")
            why = why.strip()
            if why.startswith("assert") or why.startswith("AssertionError"):
                return node, "AssertionError"
            return node, why.split(":")[0].split(" ")[0] or line.split(" ")[0]
    return "", ""


def table(rows) -> str:
    lines = ["| id | mutation | file: formula | catching test | result |",
             "|---|---|---|---|---|"]
    for m, result, (failed, why), dt in rows:
        test = failed or m.tests[0]
        res = f"{result}: {why}" if why else result
        lines.append(f"| `{m.id}` | {m.bug} | `{m.file}`: {m.formula} | "
                     f"`{test.split('::', 1)[1] if '::' in test else test}` | {res} ({dt:.0f} s) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--only", action="append", metavar="ID", help="run only this mutation (repeatable)")
    ap.add_argument("--no-baseline", action="store_true",
                    help="skip running the tests on the unmodified code first")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant (default 900)")
    ap.add_argument("--cache-dir", default=None,
                    help="numba cache for the subprocesses (default: a fixed folder in the temp dir)")
    args = ap.parse_args(argv)

    ids = [m.id for m in MUTATIONS]
    assert len(set(ids)) == len(ids), "duplicate mutation ids"
    chosen = MUTATIONS
    if args.only:
        unknown = sorted(set(args.only) - set(ids))
        if unknown:
            ap.error(f"unknown mutation id(s) {unknown}; valid: {ids}")
        chosen = [m for m in MUTATIONS if m.id in args.only]
    if args.list:
        for m in chosen:
            print(f"{m.id:20s} {m.file}: {m.formula}\n{'':20s} {m.bug}: {m.original!r} -> "
                  f"{m.mutated!r}\n{'':20s} caught by {', '.join(m.tests)}")
        return 0
    check_snippets(chosen)
    dirty = [m.file for m in chosen if not git_clean(m.file)]
    if dirty:
        print(f"mutation_check: uncommitted changes in {sorted(set(dirty))}; commit or stash "
              "them first (the files are restored from their current contents, and checked "
              "against git)", file=sys.stderr)
        return 2
    cache_dir = Path(args.cache_dir) if args.cache_dir else \
        Path(tempfile.gettempdir()) / f"dtfe-hydro-mutation-numba-{hashlib.sha1(str(ROOT).encode()).hexdigest()[:8]}"
    cache_dir.mkdir(parents=True, exist_ok=True)
    signal.signal(signal.SIGTERM, _on_sigterm)
    t_start = time.perf_counter()

    if not args.no_baseline:
        tests = sorted({t for m in chosen for t in m.tests})
        print(f"baseline: {len(tests)} tests on the unmodified code ...", flush=True)
        rc, out, dt = run_pytest(tests, cache_dir, args.timeout * 2)
        if rc != 0:
            print(out[-4000:], file=sys.stderr)
            print(f"mutation_check: the tests fail on the unmodified code (rc {rc}); fix that "
                  "first", file=sys.stderr)
            return 2
        print(f"baseline passed in {dt:.0f} s", flush=True)

    rows, survived = [], []
    try:
        for k, m in enumerate(chosen, 1):
            rc, out, dt, fresh = apply_and_run(m, cache_dir, args.timeout)
            failed = first_failure(out)
            if rc is None:
                result = "timeout"
            elif rc in (1, 2):     # tests failed (1) or the mutant broke collection (2)
                result = "caught"
            elif rc == 0:
                result = "survived"
            else:
                print(out[-3000:], file=sys.stderr)
                print(f"mutation_check: pytest exit code {rc} for {m.id} (test ids wrong?)",
                      file=sys.stderr)
                return 2
            if result != "caught":
                survived.append(m.id)
            rows.append((m, result, failed, dt))
            note = f" [fresh numba cache: imported by {', '.join(fresh)}]" if fresh else ""
            print(f"[{k}/{len(chosen)}] {m.id}: {result} in {dt:.0f} s "
                  f"{('by ' + failed[0] + ' (' + failed[1] + ')') if failed[0] else ''}{note}",
                  flush=True)
    except (KeyboardInterrupt, Interrupted):
        print("\ninterrupted; every file was restored", file=sys.stderr)
        if rows:
            print(table(rows))
        return 130
    print()
    print(table(rows))
    print(f"\n{len(rows) - len(survived)}/{len(rows)} mutants caught in "
          f"{time.perf_counter() - t_start:.0f} s")
    if survived:
        print(f"survived or timed out: {', '.join(survived)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
