"""Density estimators for the hydro core, selected by name."""
from __future__ import annotations

from .base import DensityResult, Estimator, PairSet
from .dtfe_estimator import DTFEEstimator
from .sph_estimator import SPHEstimator

ESTIMATORS = {"sph": SPHEstimator, "dtfe": DTFEEstimator}


def get_estimator(name: str, **params) -> Estimator:
    """An estimator by name ("sph" or "dtfe") with its parameters."""
    if isinstance(name, Estimator):
        return name
    if name not in ESTIMATORS:
        raise ValueError(f"unknown estimator {name!r}; valid names: {sorted(ESTIMATORS)}")
    return ESTIMATORS[name](**params)


__all__ = ["Estimator", "DensityResult", "PairSet", "get_estimator", "ESTIMATORS", "DTFEEstimator", "SPHEstimator"]
