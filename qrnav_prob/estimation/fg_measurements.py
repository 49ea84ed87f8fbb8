"""The factor graph estimator's measurements: Pose2 algebra, sighting factors, predictive likelihoods, seeds.

Pure functions over numpy arrays and the shared sighting model, kept apart
from the bank of smoothers that uses them.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np

from ..angles import wrap
from ..records import Sighting
from .inverse_sensor import direction_from_sign, pose_from_sighting

YAW_ONLY_SIGMA_M = 1e3  # position sigma of the yaw-only prior factor


# -- Pose2 algebra on numpy arrays (right perturbations, as gtsam) ------------------------
def compose(p: np.ndarray, d: np.ndarray) -> np.ndarray:
    """p o d for (H, 3) poses p and one (3,) increment d."""
    c, s = np.cos(p[:, 2]), np.sin(p[:, 2])
    return np.stack([p[:, 0] + c * d[0] - s * d[1], p[:, 1] + s * d[0] + c * d[1], wrap(p[:, 2] + d[2])], 1)


def adjoint_of_inverse(d: np.ndarray) -> np.ndarray:
    """Ad(d^-1): moves a right perturbation of p to one of p o d."""
    c, s = math.cos(d[2]), math.sin(d[2])
    ix, iy = -(c * d[0] + s * d[1]), -(-s * d[0] + c * d[1])  # translation of d^-1
    ci, si = c, -s
    return np.array([[ci, -si, iy], [si, ci, -ix], [0.0, 0.0, 1.0]])


def samples_of(poses: np.ndarray, covs: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(H, S, 3) poses drawn through fixed standard normals (S, 3) from each hypothesis's Gaussian."""
    chol = np.linalg.cholesky(covs + 1e-9 * np.eye(3))
    xi = np.einsum("hij,sj->hsi", chol, normals)
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    return np.stack([poses[:, 0:1] + c * xi[..., 0] - s * xi[..., 1],
                     poses[:, 1:2] + s * xi[..., 0] + c * xi[..., 1], wrap(poses[:, 2:3] + xi[..., 2])], -1)


# -- sighting factors ---------------------------------------------------------------------------
def sighting_factors(sensor, huber, key: int, z: Sighting, sign: int, yaw_guess: float) -> gtsam.NonlinearFactorGraph:
    """Landmark factor (sign centre in the robot frame) and, with a measured sign yaw, a yaw prior."""
    sr, sb, sy = sensor.sigmas(z)
    c, s = math.cos(z.bearing_rad), math.sin(z.bearing_rad)
    rot = np.array([[c, -z.range_m * s], [s, z.range_m * c]])  # d(px, py)/d(range, bearing)
    cov = rot @ np.diag([sr**2, sb**2]) @ rot.T
    graph = gtsam.NonlinearFactorGraph()
    noise = gtsam.noiseModel.Robust.Create(huber, gtsam.noiseModel.Gaussian.Covariance(cov))
    graph.add(gtsam.KnownLandmarkFactorPose2(key, sensor.sign_xy[sign].copy(),
                                             np.array([z.range_m * c, z.range_m * s]), noise))
    if sensor.uses_yaw(z):
        yaw = yaw_from_sign(sensor, z, sign, yaw_guess)
        yaw_noise = gtsam.noiseModel.Robust.Create(
            huber, gtsam.noiseModel.Diagonal.Sigmas(np.array([YAW_ONLY_SIGMA_M, YAW_ONLY_SIGMA_M, sy])))
        graph.add(gtsam.PriorFactorPose2(key, gtsam.Pose2(0.0, 0.0, yaw), yaw_noise))
    return graph


def yaw_from_sign(sensor, z: Sighting, sign: int, yaw_guess: float) -> float:
    """Robot yaw the sign's measured yaw implies; of the two planar-flip solutions, the one nearer the guess."""
    sign_yaw = sensor.sign_yaw[sign]
    options = [sign_yaw - math.pi - z.sign_yaw_rad]
    if sensor.flip_weights(z)[1] > 0:
        options.append(sign_yaw - math.pi - z.flipped_yaw_rad)
    return float(min(options, key=lambda y: abs(wrap(y - yaw_guess))))


def predictive_likelihood(sensor, poses: np.ndarray, covs: np.ndarray, normals: np.ndarray, z: Sighting,
                          idx: np.ndarray, region_credit: float) -> np.ndarray:
    """(H, C) p(z | hypothesis, sign c): the linearised innovation density times the share that sees c.

    Linearised (as the smoother is) rather than sampled, so that a hypothesis
    much broader than the sighting still gets its true likelihood; the
    visibility gate (range, field of view, readable angle, walls) is the
    share of the hypothesis's fixed samples that see the sign, counted as
    full once it reaches region_credit: a Gaussian cannot be conditioned on
    the region that sees the sign, so without the credit a hypothesis
    straddling an occlusion edge would pay the same share on every sighting.
    """
    n_h, n_c = len(poses), len(idx)
    sr, sb, sy = sensor.sigmas(z)
    d = sensor.sign_xy[idx][None, :, :] - poses[:, None, :2]  # (H, C, 2)
    r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1e-6)
    bearing = wrap(np.arctan2(d[..., 1], d[..., 0]) - poses[:, None, 2])
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    # d(range, bearing)/d(world x, y), then to the right perturbation (body-frame x, y) by R(yaw)
    dr = -d / r[..., None]
    db = np.stack([d[..., 1], -d[..., 0]], -1) / (r**2)[..., None]
    rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (H, 1, 2, 2)
    jac = np.zeros((n_h, n_c, 3, 3))
    jac[..., 0, :2] = np.einsum("hci,hcij->hcj", dr, np.broadcast_to(rot, (n_h, n_c, 2, 2)))
    jac[..., 1, :2] = np.einsum("hci,hcij->hcj", db, np.broadcast_to(rot, (n_h, n_c, 2, 2)))
    jac[..., 1, 2] = -1.0
    jac[..., 2, 2] = -1.0  # relative sign yaw = sign yaw - yaw - pi
    use_yaw = sensor.uses_yaw(z)
    m = 3 if use_yaw else 2
    jac = jac[..., :m, :]
    innov_cov = jac @ covs[:, None] @ np.swapaxes(jac, -1, -2) + np.diag([sr**2, sb**2, sy**2][:m])
    inv = np.linalg.inv(innov_cov)
    norm = 1.0 / np.sqrt((2 * math.pi) ** m * np.linalg.det(innov_cov))
    res = [z.range_m - r, wrap(z.bearing_rad - bearing)]
    if use_yaw:
        rel = wrap(sensor.sign_yaw[idx][None, :] - poses[:, None, 2] - math.pi)
        weights = sensor.flip_weights(z)
        dens = sum(w * _gauss(np.stack(res + [wrap(f * z.sign_yaw_rad - rel)], -1), inv)
                   for f, w in zip((1.0, -1.0), weights, strict=True) if w > 0)
    else:
        dens = _gauss(np.stack(res, -1), inv)
    pts = samples_of(poses, covs, normals)  # visibility share from the fixed samples
    pairs_p = np.repeat(pts.reshape(-1, 3), n_c, 0)
    pairs_s = np.tile(idx, n_h * len(normals))
    _, _, _, vis = sensor.visibility.expected_pairs(pairs_p, pairs_s)
    seen = vis.reshape(n_h, len(normals), n_c).mean(1)
    return norm * dens * np.minimum(seen / region_credit, 1.0)


def _gauss(nu: np.ndarray, inv: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * np.einsum("...i,...ij,...j->...", nu, inv, nu))


def proposals(sensor, z: Sighting, idx: np.ndarray, n_s: int, cone_step_deg: float,
              rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poses the sighting implies, per candidate sign and yaw solution: (P, S, 3) draws, (P,) signs and (P,)
    shares of the likelihood each proposal carries (a flip's weight; without a measured yaw, its cone slice).

    The inverse sensor model (``inverse_sensor``) with n_s draws of the
    sighting noise per proposal; without a measured yaw, psi spans the
    readable cone in cone_step_deg steps.
    """
    sr, sb, sy = sensor.sigmas(z)
    noise = rng.standard_normal((3, n_s))
    if sensor.uses_yaw(z):
        weights = sensor.flip_weights(z)
        both = weights[1] > 0 and abs(wrap(z.flipped_yaw_rad - z.sign_yaw_rad)) > 1e-3
        reads = [z.sign_yaw_rad, z.flipped_yaw_rad] if both else [z.sign_yaw_rad]
        signs = np.tile(idx, len(reads))
        rel = np.repeat(np.array(reads), len(idx))[:, None] + sy * noise[2][None, :]
        shares = np.repeat(np.array(weights if both else (1.0,)), len(idx))
    else:
        step = math.radians(cone_step_deg)
        offsets = np.arange(-sensor.readable, sensor.readable + 1e-9, step)
        signs = np.repeat(idx, len(offsets))
        cone = np.tile(offsets, len(idx))[:, None] + 0.5 * step * (2 * rng.random(n_s) - 1)[None, :]
        shares = np.full(len(signs), step)
    r = np.abs(z.range_m + sr * noise[0])[None, :]
    b = (z.bearing_rad + sb * noise[1])[None, :]
    if sensor.uses_yaw(z):
        psi = direction_from_sign(sensor.sign_yaw[signs][:, None], b, rel)
    else:
        psi = sensor.sign_yaw[signs][:, None] + cone
    poses = pose_from_sighting(sensor.sign_xy[signs, 0][:, None], sensor.sign_xy[signs, 1][:, None], psi, r, b)
    return poses, signs, shares


def proposal_weights(poses: np.ndarray, signs: np.ndarray, shares: np.ndarray, z: Sighting, sensor, free,
                     prior_density, survival) -> tuple[np.ndarray, np.ndarray]:
    """(P,) evidence of each proposal under the put-down prior, and (P, S) which of its draws are consistent.

    The prior density x the share of the poses the sighting implies from that sign (its noise drawn S times)
    that are in free space and see the sign, x the share whose odometry since the put-down, driven back, stays
    in the corridors (``survival``, or None without a history; smoothed by one half sample so that sampling
    noise alone never zeroes a hypothesis), x the range (polar Jacobian), x the proposal's likelihood share.
    """
    n_p, n_s = poses.shape[:2]
    flat = poses.reshape(-1, 3)
    _, _, _, visible = sensor.visibility.expected_pairs(flat, np.repeat(signs, n_s))
    ok = (visible & free.contains(flat[:, 0], flat[:, 1])).reshape(n_p, n_s)
    weight = (prior_density(flat).reshape(n_p, n_s) * ok).mean(1) * z.range_m * shares
    alive = survival(flat)
    if alive is not None:
        alive = (alive.reshape(n_p, n_s) * ok).sum(1)
        weight = weight * (alive + 0.5) / (ok.sum(1) + 1.0)
    return weight, ok
