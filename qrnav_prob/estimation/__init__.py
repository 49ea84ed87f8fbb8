"""Estimators behind one interface: 'pf' (particle filter), 'exact' (grid Bayes), 'fg' (factor graph)."""

from __future__ import annotations

import numpy as np

from ..mapmodel import MapModel
from .base import Estimator, EstimatorConfig, SightingOutcome
from .records import Belief, OdometryIncrement, Pose2D, Sighting, SignAssociation

ESTIMATOR_NAMES = ("pf", "fg", "exact")
# what the navigator runs on unless told otherwise: the particle filter, measured best for missions on DIEM
# (README, Results: on the same 300 kidnap trials, success 0.990 vs fg 0.977, no wrong transition vs 2, at 0.6x
# the CPU); the factor graph tracks better (RMSE 0.078 vs 0.113 m) and is one parameter away
DEFAULT_ESTIMATOR = "pf"


def make_estimator(name: str, model: MapModel, rng: np.random.Generator, config: EstimatorConfig | None = None,
                   **options) -> Estimator:
    """An estimator by name; ``options`` go to its own config (e.g. n_particles=500)."""
    from ..errors import ConfigError

    if name == "pf":
        from .particle_filter import ParticleFilter, ParticleFilterConfig

        return ParticleFilter(model, rng, config, ParticleFilterConfig(**options))
    if name == "exact":
        from .grid_filter import GridBayesFilter, GridFilterConfig

        return GridBayesFilter(model, rng, config, GridFilterConfig(**options))
    if name == "fg":
        from .factor_graph import FactorGraphConfig, FactorGraphEstimator

        return FactorGraphEstimator(model, rng, config, FactorGraphConfig(**options))
    raise ConfigError("estimator", f"unknown estimator '{name}' (one of {', '.join(ESTIMATOR_NAMES)})")


__all__ = ["Belief", "Estimator", "EstimatorConfig", "OdometryIncrement", "Pose2D", "Sighting", "SightingOutcome",
           "SignAssociation",
           "make_estimator", "ESTIMATOR_NAMES", "DEFAULT_ESTIMATOR"]
