"""The inverse sensor model: where the robot is when it reads a given sign at (range, bearing, sign yaw).

One formula for every user (the particle filter's put-down proposal and its
sensor resetting, the factor graph's seeding, the simulator's put-downs in
front of a sign). With the sign at s facing sign_yaw, range r, bearing b
(left positive) and relative sign yaw y (0: the sign looks straight back at
the camera), the line of sight leaves the sign at psi = sign_yaw + b - y; the
robot is at s + r (cos psi, sin psi) with yaw psi + pi - b. Without a measured
sign yaw, psi spans the sign's readable cone.
"""

from __future__ import annotations

import math

import numpy as np

from ..angles import TWO_PI, wrap
from ..records import Sighting
from .quasi_random import grouped_uniform_points, normal_from_uniform


def direction_from_sign(sign_yaw, bearing, rel_yaw):
    """psi: the direction from the sign to the camera, for a measured bearing and relative sign yaw."""
    return sign_yaw + bearing - rel_yaw


def pose_from_sighting(sign_x, sign_y, psi, range_m, bearing) -> np.ndarray:
    """(N, 3) robot poses at ``range_m`` from the sign along ``psi``, reading it at ``bearing``."""
    x = sign_x + range_m * np.cos(psi)
    y = sign_y + range_m * np.sin(psi)
    return np.stack([x, y, wrap(psi + np.pi - bearing)], -1)


def sample_poses(sensor, z: Sighting, idx: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n poses from q(x) = mean over candidate signs (and yaw flips) of the pose distribution z implies.

    Stratified: an equal share per candidate sign and, where the sign yaw may
    be either planar solution (``flip_weights``), per flip (the yaw read and
    ``Sighting.flipped_yaw_rad``); the noise of range, bearing and yaw comes from
    quasi-random points evenly spread within each (sign, flip) group, the
    same points for every group (common random numbers), so that twin signs
    get congruent clouds and a later sighting both explain alike weighs them
    alike.
    """
    sr, sb, sy = sensor.sigmas(z)
    strata = np.arange(n)
    which = idx[strata % len(idx)]
    u = grouped_uniform_points(n, 3, 2 * len(idx), rng, common=True)
    g = normal_from_uniform(u)
    r = np.abs(z.range_m + sr * g[:, 0])
    b = z.bearing_rad + sb * g[:, 1]
    if sensor.uses_yaw(z):
        read = z.sign_yaw_rad
        if _both_flips(sensor, z):  # every other (sign, flip) group: the other planar solution
            read = np.where((strata // len(idx)) % 2 == 0, z.sign_yaw_rad, z.flipped_yaw_rad)
        rel_yaw = read + sy * g[:, 2]
        psi = direction_from_sign(sensor.sign_yaw[which], b, rel_yaw)
    else:
        psi = sensor.sign_yaw[which] + sensor.readable * (2 * u[:, 2] - 1)
    return pose_from_sighting(sensor.sign_xy[which, 0], sensor.sign_xy[which, 1], psi, r, b)


def _both_flips(sensor, z: Sighting) -> bool:
    """Whether the proposal samples both planar solutions (half each): whenever the flip has any weight."""
    return sensor.flip_weights(z)[1] > 0


def proposal_strata(n: int, idx: np.ndarray) -> np.ndarray:
    """Which quasi-random point each of ``sample_poses``' n draws took: the same one in every (sign, flip) group.

    Draws of one stratum sit alike relative to their own signs; moving them
    with the same noise (``sample_motion``'s strata) keeps twin signs' clouds
    congruent.
    """
    return np.arange(n) // (2 * len(idx))


def proposal_density(sensor, poses: np.ndarray, z: Sighting, idx: np.ndarray) -> np.ndarray:
    """q(x) of ``sample_poses`` at (N, 3) poses.

    The change of variables (r, b, rel_yaw) -> (x, y, yaw) has Jacobian r,
    (r, b, psi) -> (x, y, yaw) too, so q is the measurement density at the
    pose's predicted measurement divided by its range.
    """
    sr, sb, sy = sensor.sigmas(z)
    sx = sensor.sign_xy[idx, 0][None, :]
    sy_ = sensor.sign_xy[idx, 1][None, :]
    dx = poses[:, 0:1] - sx
    dy = poses[:, 1:2] - sy_
    r = np.maximum(np.hypot(dx, dy), 1e-6)
    psi = np.arctan2(dy, dx)
    b = wrap(psi + np.pi - poses[:, 2:3])
    dens = (np.exp(-0.5 * ((r - z.range_m) / sr) ** 2) / (math.sqrt(TWO_PI) * sr)
            * np.exp(-0.5 * (wrap(b - z.bearing_rad) / sb) ** 2) / (math.sqrt(TWO_PI) * sb) / r)
    if sensor.uses_yaw(z):
        rel_yaw = wrap(sensor.sign_yaw[idx][None, :] - poses[:, 2:3] - np.pi)
        g = np.exp(-0.5 * (wrap(rel_yaw - z.sign_yaw_rad) / sy) ** 2)
        if _both_flips(sensor, z):
            g = 0.5 * (g + np.exp(-0.5 * (wrap(rel_yaw - z.flipped_yaw_rad) / sy) ** 2))
        dens = dens * g / (math.sqrt(TWO_PI) * sy)
    else:
        in_cone = np.abs(wrap(psi - sensor.sign_yaw[idx][None, :])) <= sensor.readable
        dens = np.where(in_cone, dens / (2 * sensor.readable), 0.0)
    return dens.mean(1)
