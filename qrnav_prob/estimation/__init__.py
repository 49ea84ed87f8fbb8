"""Estimators behind one interface: 'pf' (particle filter), 'exact' (grid Bayes), 'fg' (factor graph)."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..mapmodel import MapModel
from ..records import Belief, OdometryIncrement, Pose2D, Sighting, SignAssociation
from ..settings import override
from .base import Estimator, EstimatorConfig, SightingOutcome
from .grid_filter import GridBayesFilter, GridFilterConfig
from .particle_filter import ParticleFilter, ParticleFilterConfig

ESTIMATOR_NAMES = ("pf", "fg", "exact")
# what the navigator runs on unless told otherwise: the particle filter, measured best for missions on DIEM
# (docs/results: on the same kidnap trials, more successes and fewer wrong transitions than fg, at 0.6x the
# CPU); the factor graph tracks better and is one parameter away
DEFAULT_ESTIMATOR = "pf"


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
