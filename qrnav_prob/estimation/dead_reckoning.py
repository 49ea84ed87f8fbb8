"""Dead reckoning from a typed start pose: what the original system's pose amounted to.

Not an estimator in the probabilistic sense (it is always 'sure'); it exists
so that the baseline runs through the same executor and metrics as ours.
"""

from __future__ import annotations

import math

import numpy as np

from ..records import Belief, Pose2D, Sighting
from .base import Estimator


class DeadReckoning(Estimator):
    name = "deadreckoning"

    def __init__(self, model, rng, config=None, start: Pose2D | None = None):
        super().__init__(model, rng, config)
        self.pose = (start or Pose2D(*model.nodes[model.node_names[0]].centre, 0.0)).as_array()

    is_global = False  # the original never doubted its pose

    def put_back(self, pose: np.ndarray) -> None:
        """The original's kidnap rule: the robot is assumed to be where its last leg started."""
        self.pose = np.asarray(pose, float).copy()

    def _apply_motion(self, rot1, trans, rot2):
        h = self.pose[2] + rot1
        self.pose = np.array([self.pose[0] + trans * math.cos(h), self.pose[1] + trans * math.sin(h),
                              (h + rot2 + math.pi) % (2 * math.pi) - math.pi])

    def _apply_sighting(self, z: Sighting, idx: np.ndarray) -> None:
        pass  # the original used signs as commands only, never as landmarks

    def _apply_unseen(self, window) -> None:
        pass  # nor what it did not see

    def _apply_scan(self, scan) -> None:
        pass  # its lidar only kept it off the walls

    def _go_global(self, lift_pose):
        pass  # the original never doubted its pose

    def _set_gaussian(self, mean, cov):
        self.pose = np.asarray(mean, float).copy()

    def weighted_poses(self) -> tuple[np.ndarray, np.ndarray]:
        return self.pose[None, :].copy(), np.ones(1)

    def belief(self) -> Belief:
        dist = np.zeros(self.map.n_states)
        s = int(self.map.state_index(self.pose[0:1], self.pose[1:2], self.pose[2:3])[0])
        if s >= 0:
            dist[s] = 1.0
        else:
            dist[:] = 1.0 / self.map.n_states
        return self._belief_from(dist, self.pose.copy(), np.zeros((3, 3)), 1.0, False)
