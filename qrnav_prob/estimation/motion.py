"""The odometry motion model, one implementation for every estimator (Probabilistic Robotics, Table 5.6).

A motion between two odometry poses is (rot1, trans, rot2); its noise grows
with rotation and translation (alpha1..alpha4, variance form). The particle
filter samples it (``sample_motion``), the rival-mode tracker and the factor
graph propagate Gaussians through its linearisation (``move_gaussians``,
``increment_covariance``), the exact grid filter integrates it, and a pose
proposed by a sighting after a put-down is driven back along the odometry
since then (``survives_history``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..angles import TWO_PI, wrap
from ..profiles.odometry import OdometryProfile
from ..records import motion_deltas, then_move
from ..settings import Settings, param


@dataclass(frozen=True)
class MotionModelConfig(Settings):
    """Odometry noise, variance form: var(rot1) = a1*rot1^2 + a2*trans^2, var(trans) = a3*trans^2 + a4*rot^2.

    Defaults: 10% of distance (sqrt(0.01)) and of rotation, wider than the
    Create 3's 5-10% so that the filter tolerates the detours and slip of real
    corridors; ``from_drift`` derives them from an odometry profile.
    """

    alpha1: float = param(0.01, "rotation noise per rotation (variance ratio)", unit="rad^2/rad^2", lo=0.0)
    alpha2: float = param(0.002, "rotation noise per translation", unit="rad^2/m^2", lo=0.0)
    alpha3: float = param(0.01, "translation noise per translation (variance ratio)", unit="m^2/m^2", lo=0.0)
    alpha4: float = param(0.0005, "translation noise per rotation", unit="m^2/rad^2", lo=0.0)
    scale_sigma: float = param(0.0, "prior spread of each particle's odometry scale error (systematic part)",
                               lo=0.0, hi=0.5)
    turn_scale_sigma: float = param(0.0, "prior spread of each particle's turn scale error", lo=0.0, hi=0.5)
    scale_walk: float = param(0.002, "random walk of a particle's scale errors per metre or radian, so that they "
                                     "can follow what the sightings say", lo=0.0, hi=0.1)

    def variances(self, rot1: float, trans: float, rot2: float) -> tuple[float, float, float]:
        """Noise variances of (rot1, trans, rot2) for one increment (Probabilistic Robotics Table 5.6)."""
        return (self.alpha1 * rot1**2 + self.alpha2 * trans**2,
                self.alpha3 * trans**2 + self.alpha4 * (rot1**2 + rot2**2),
                self.alpha1 * rot2**2 + self.alpha2 * trans**2)


STEP_M = 0.1  # odometry is applied in steps of about this much travel (EstimatorConfig.update_min_d)
STEP_RAD = 0.1  # ... or this much turn (update_min_a)


def motion_config_for(profile: OdometryProfile, base: MotionModelConfig | None = None) -> MotionModelConfig:
    """The estimators' motion model for an odometry profile, ``profile.filter_inflation`` times its errors.

    The random part as per-step variances of the odometry motion model over
    steps of ~STEP_M / STEP_RAD (a random walk: variance per metre or radian,
    whatever the step), the systematic part as the prior spread of the
    per-particle scale errors (``sample_motion``'s ``scales``).
    """
    k = profile.filter_inflation
    base = base or MotionModelConfig()
    return dataclasses.replace(
        base, alpha1=(k * profile.turn_walk) ** 2 / STEP_RAD, alpha2=(k * profile.heading_walk) ** 2 / STEP_M,
        alpha3=(k * profile.trans_walk) ** 2 / STEP_M, scale_sigma=k * profile.scale_sigma,
        turn_scale_sigma=k * profile.turn_scale_sigma)


def standard_normal(rng: np.random.Generator, rows: int, n: int) -> np.ndarray:
    """(rows, n) standard normal draws in float32, by Box-Muller from ``rng``'s raw 64-bit draws.

    The particle filter's motion and kernel noise: numpy's ziggurat costs ~15 ns a draw here, one compiled
    pass over raw draws (``kernels.box_muller``) ~1. 24-bit uniforms cut the tails at 5.8 sigma, irrelevant
    for motion noise. A bit generator other than PCG64 goes by numpy's float32 uniforms and float64 math.
    """
    half = (rows * n + 1) // 2
    if type(rng.bit_generator) is np.random.PCG64:
        return kernels.box_muller(rng.bit_generator.random_raw(half), rows, n)
    u = rng.random((2, half))
    radius = np.sqrt(-2.0 * np.log1p(-u[0]))  # u < 1: the log is finite
    out = np.concatenate([radius * np.cos(TWO_PI * u[1]), radius * np.sin(TWO_PI * u[1])]).astype(np.float32)
    return out[: rows * n].reshape(rows, n)


def sample_motion(poses: np.ndarray, rot1: float, trans: float, rot2: float, cfg: MotionModelConfig,
                  rng: np.random.Generator, strata: np.ndarray | None = None,
                  scales: np.ndarray | None = None) -> np.ndarray:
    """sample_motion_model_odometry for (N, 3) poses; returns new (N, 3) poses.

    ``strata``: an int per pose; poses with the same one share their noise draws (common random numbers: see
    ``inverse_sensor.proposal_strata``). ``scales``: (N, 2) per-pose errors of the odometry's distance and turn
    scale (the systematic part: the pose moves ``trans * (1 + scales[:, 0])``, turns ``rot * (1 + scales[:, 1])``).
    """
    rot1, trans, rot2 = float(rot1), float(trans), float(rot2)
    sd_rot1, sd_trans, sd_rot2 = (math.sqrt(v) for v in cfg.variances(rot1, trans, rot2))
    columns = len(poses) if strata is None else int(strata.max()) + 1
    noise = standard_normal(rng, 3, columns)
    out = np.empty_like(poses)
    kernels.odometry_moves(poses, noise, _NO_STRATA if strata is None else strata,
                           _NO_SCALES if scales is None else scales, rot1, trans, rot2, sd_rot1, sd_trans, sd_rot2,
                           out)
    return out


_NO_STRATA = np.zeros(0, np.int64)  # (the kernel's "every pose its own draws")
_NO_SCALES = np.zeros((0, 2))  # (... "no scale errors")


def draw_scales(cfg: MotionModelConfig, n: int, rng: np.random.Generator) -> np.ndarray | None:
    """(n, 2) per-particle distance and turn scale errors from their prior; None when the model has none."""
    if cfg.scale_sigma == 0.0 and cfg.turn_scale_sigma == 0.0:
        return None
    return rng.standard_normal((n, 2)) * np.array([cfg.scale_sigma, cfg.turn_scale_sigma])


def move_gaussians(mean: np.ndarray, cov: np.ndarray, rot1: float, trans: float, rot2: float,
                   cfg: MotionModelConfig) -> tuple[np.ndarray, np.ndarray]:
    """(K, 3) means and (K, 3, 3) covariances of poses after the motion, by the linearised model.

    First order in the pose and the noise: x' = x + trans cos(t + rot1), ...,
    so cov' = F cov F^T + G diag(variances) G^T with F = d(pose')/d(pose) and
    G = d(pose')/d(rot1, trans, rot2). A test holds it to 200000 sampled moves.
    """
    var = np.array(cfg.variances(rot1, trans, rot2))
    var += (cfg.turn_scale_sigma * rot1) ** 2, (cfg.scale_sigma * trans) ** 2, (cfg.turn_scale_sigma * rot2) ** 2
    heading = mean[:, 2] + rot1
    c, s = np.cos(heading), np.sin(heading)
    new_mean = np.column_stack([mean[:, 0] + trans * c, mean[:, 1] + trans * s, wrap(heading + rot2)])
    f = np.repeat(np.eye(3)[None], len(mean), 0)
    f[:, 0, 2], f[:, 1, 2] = -trans * s, trans * c
    g = np.zeros((len(mean), 3, 3))
    g[:, 0, 0], g[:, 0, 1], g[:, 1, 0], g[:, 1, 1] = -trans * s, c, trans * c, s
    g[:, 2, 0] = g[:, 2, 2] = 1.0
    return new_mean, f @ cov @ f.transpose(0, 2, 1) + (g * var) @ g.transpose(0, 2, 1)


def increment_covariance(rot1: float, trans: float, rot2: float,
                         cfg: MotionModelConfig) -> tuple[np.ndarray, np.ndarray]:
    """The odometry increment (dx, dy, dyaw) and its covariance as a right perturbation of it (gtsam's Pose2)."""
    var = np.diag(cfg.variances(rot1, trans, rot2))
    c, s = math.cos(rot1), math.sin(rot1)
    d = np.array([trans * c, trans * s, wrap(rot1 + rot2)])
    jac = np.array([[-trans * s, c, 0.0], [trans * c, s, 0.0], [1.0, 0.0, 1.0]])  # d(dx, dy, dyaw)/d(r1, t, r2)
    cov_start = jac @ var @ jac.T  # additive in the start frame
    cd, sd = math.cos(d[2]), math.sin(d[2])
    m = np.array([[cd, sd, 0.0], [-sd, cd, 0.0], [0.0, 0.0, 1.0]])  # to the frame at the end of d
    return d, m @ cov_start @ m.T


def chunked(history: list[tuple[float, float, float]], max_m: float = 0.3,
            max_rad: float = 0.3) -> list[tuple[float, float, float]]:
    """Consecutive increments composed into chunks of at most ~max_m travel / max_rad turn.

    Driving poses back through the corridors needs a wall check every few
    decimetres, not every 0.1 m update; the chunk's noise (PR's model on the
    composed increment) is a little wider than the pieces', never narrower.
    """
    out = []
    dx = dy = dyaw = moved = turned = 0.0
    for rot1, trans, rot2 in history:
        dx, dy, dyaw = then_move(dx, dy, dyaw, rot1, trans, rot2)
        moved, turned = moved + abs(trans), turned + abs(rot1) + abs(rot2)
        if moved >= max_m or turned >= max_rad:
            out.append(motion_deltas(dx, dy, dyaw))
            dx = dy = dyaw = moved = turned = 0.0
    if moved or turned:
        out.append(motion_deltas(dx, dy, dyaw))
    return out


def survives_history(poses: np.ndarray, history: list, motion: MotionModelConfig, free,
                     rng: np.random.Generator, unseen=None) -> np.ndarray:
    """The put-down prior's factor for poses proposed by a sighting: each pose driven back along the history.

    ``history``: odometry increments (rot1, trans, rot2) since the put-down,
    with the negative-information windows (``unseen.UnseenWindow``) where
    they were taken. A pose from which the robot's odometry runs through a
    wall is not where it was (factor 0); one from which a window should have
    read a sign that it did not read is less likely by ``unseen``'s factor.
    Each pose is driven back with its own draw of the wheels' systematic
    error (``draw_scales``: a scale and a turn bias for the whole history), as
    the real odometry errs: with the random part alone, a long history driven
    back from the true pose grazes a wall and only poses beside it survive.
    """
    n = len(poses)
    weight = np.ones(n)
    x, y, t = (np.array(poses[:, k], float) for k in range(3))
    scales = draw_scales(motion, n, rng)
    move, turn = (np.ones(n), np.ones(n)) if scales is None else (1.0 + scales[:, 0], 1.0 + scales[:, 1])
    for item in reversed(_runs(history)):
        if not isinstance(item, list):  # a window, at the pose the drive back has reached
            if unseen is not None:
                weight *= unseen.factor(np.column_stack([x, y, t]), item)
            continue
        chunks = np.array([(rot1, trans, rot2, *(math.sqrt(v) for v in motion.variances(rot1, trans, rot2)))
                           for rot1, trans, rot2 in reversed(chunked(item))]).reshape(-1, 6)
        noise = rng.standard_normal((len(chunks), n, 3))  # (the draws chunk after chunk, as one at a time)
        kernels.drive_back(x, y, t, weight, move, turn, chunks, noise, free.raster_flat, free.x_min, free.y_min,
                           1.0 / free.resolution, free.width, free.height)
    return weight


def _runs(history: list) -> list:
    """The history as runs of increments (lists) between the other items (windows), in order."""
    out: list = []
    for item in history:
        if isinstance(item, tuple):
            if not out or not isinstance(out[-1], list):
                out.append([])
            out[-1].append(item)
        else:
            out.append(item)
    return out
