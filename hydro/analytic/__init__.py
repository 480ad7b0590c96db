"""Analytic reference solutions for the validation suite (Riemann problem, Sedov-Taylor)."""
