"""The factor graph estimator's settings, apart from it so that reading a configuration never imports gtsam."""

from __future__ import annotations

from dataclasses import dataclass

from ..settings import Settings, param


@dataclass(frozen=True)
class FactorGraphConfig(Settings):
    lag_keys: int = param(10, "fixed-lag window, in sighting poses", lo=1)
    max_hypotheses: int = param(32, "hypotheses kept in the bank", lo=1)
    prune_ratio: float = param(1e-4, "drop hypotheses lighter than this share of the best", lo=0.0, hi=1.0,
                               hi_open=True)
    branch_ratio: float = param(0.01, "a second sign explaining a sighting this well (vs the best) branches",
                                lo=0.0, hi=1.0, lo_open=True)
    merge_distance_m: float = param(0.3, "hypotheses this close merge", unit="m", lo=0.0)
    merge_angle_deg: float = param(15.0, "... and this close in yaw", unit="deg", lo=0.0)
    huber_k: float = param(2.0, "robust noise threshold, in sigmas", lo=0.0, lo_open=True)
    samples: int = param(64, "per hypothesis: for the predictive likelihood, free space and state mass", lo=8)
    unannounced_kidnap_prior: float = param(1e-3, "prior mass of 'moved by hand, unannounced' when nothing fits",
                                            lo=0.0, hi=1.0, hi_open=True)
    surprise_ratio: float = param(10.0, "'nothing fits': the bank's likelihood is below this times the floor",
                                  lo=0.0)
    cone_step_deg: float = param(10.0, "without a measured sign yaw, proposals every this many degrees",
                                 unit="deg", lo=0.0, hi=90.0, lo_open=True)
    region_credit: float = param(0.5, "a hypothesis this much inside a region counts as in it", lo=0.0, hi=1.0,
                                 lo_open=True)
    proposal_samples: int = param(256, "draws of the sighting noise per proposal", lo=8)
