"""qrnav_prob: a probabilistic, localisation-aware QR road-sign navigator.

The core (map model, estimators, perception, navigator, simulator) imports no
ROS; the ROS 2 nodes live in :mod:`qrnav_prob.ros` and are thin translators.
"""

__version__ = "0.1.0"
