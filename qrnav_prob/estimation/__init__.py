"""Estimators behind one interface: 'pf' (particle filter), 'exact' (grid Bayes), 'fg' (factor graph)."""

from __future__ import annotations

import numpy as np

from ..defaults import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES
from ..errors import ConfigError
from ..mapmodel import MapModel
from ..records import Belief, OdometryIncrement, Pose2D, Sighting, SignAssociation
from ..settings import override
from .base import Estimator, EstimatorConfig, SightingOutcome
from .grid_filter import GridBayesFilter, GridFilterConfig
from .particle_filter import ParticleFilter, ParticleFilterConfig


def estimator_config_class(name: str):
    """The config dataclass of estimator ``name``."""
    if name == "pf":
        return ParticleFilterConfig
    if name == "exact":
        return GridFilterConfig
    if name == "fg":
        from .factor_graph import FactorGraphConfig  # gtsam: a heavy import only the factor graph needs

        return FactorGraphConfig
    raise ConfigError("estimator", f"unknown estimator '{name}' (one of {', '.join(ESTIMATOR_NAMES)})")


def make_estimator(name: str, model: MapModel, rng: np.random.Generator, config: EstimatorConfig | None = None,
                   own=None, **options) -> Estimator:
    """An estimator by name, with its own config ``own`` (or the defaults) and ``options`` as overrides of it.

    Options are the own config's fields, dotted for nested sections: ``n_particles=500``,
    ``**{"rivals.tracking": False}``.
    """
    own = override(own if own is not None else estimator_config_class(name)(), options)
    if name == "pf":
        return ParticleFilter(model, rng, config, own)
    if name == "exact":
        return GridBayesFilter(model, rng, config, own)
    from .factor_graph import FactorGraphEstimator  # gtsam: heavy (the name was checked above)

    return FactorGraphEstimator(model, rng, config, own)


__all__ = ["Belief", "Estimator", "EstimatorConfig", "OdometryIncrement", "Pose2D", "Sighting", "SightingOutcome",
           "SignAssociation", "make_estimator", "estimator_config_class", "ESTIMATOR_NAMES", "DEFAULT_ESTIMATOR"]
