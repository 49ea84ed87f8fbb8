"""qrnav_prob: a probabilistic, localisation-aware QR road-sign navigator.

The core (map model, estimators, perception, navigator, simulator) imports no
ROS; the ROS 2 nodes live in :mod:`qrnav_prob.ros` and are thin translators.
"""

import os

# The filters' arrays are a few thousand elements: there OpenBLAS threads only spin on the other cores (measured:
# +39% process CPU in `qrnav experiment kidnap`, two workers slowing each other). One thread unless told otherwise;
# this acts only when qrnav_prob is imported before numpy (the CLI and the ROS nodes are).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
