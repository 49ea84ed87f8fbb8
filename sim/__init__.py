"""The 2D kinematic simulator and its Monte Carlo experiments, around the same core code the robot runs."""

import qrnav_prob  # noqa: F401  (first: it keeps OpenBLAS to one thread, which it can do only before numpy loads)
