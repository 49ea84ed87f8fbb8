"""Typed records the estimators take and give. Validated on construction.

Frames: poses are (x, y, yaw) in the map frame [m, m, rad]. A sighting is in
the camera frame: ``range_m`` to the sign centre, ``bearing_rad`` positive to
the left of the optical axis, ``sign_yaw_rad`` the sign's facing direction
relative to the reverse optical axis (0 = the sign looks straight back at the
camera, positive = its face turned to the camera's left).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .angles import wrap
from .errors import InputError

MAX_ODOM_SPEED_M_S = 3.0  # a Create3 drives at most 0.46 m/s; beyond this the message is absurd
MAX_ODOM_STEP_M = 2.0  # one increment longer than this is refused whatever its duration
MIN_SIGHTING_RANGE_M = 0.02  # a camera cannot read a code closer than this (it would not fit the frame)
MAX_SIGHTING_RANGE_M = 50.0
# what the likelihoods can take without overflow or a singular system: a reported noise outside these is not a
# measurement (a sigma of 1e300 overflowed every estimator's density; 1e-300 made gtsam's system indeterminate)
SIGMA_BOUNDS = {"range_sigma_m": (1e-4, 10.0), "bearing_sigma_rad": (1e-5, math.pi),
                "sign_yaw_sigma_rad": (1e-5, math.pi)}
MAX_SCAN_BEAMS = 8192


def _finite(where: str, **values: float) -> None:
    for v in values.values():  # the common case, checked first: every record passes here at sensor rate
        if not (isinstance(v, float) and math.isfinite(v)):
            break
    else:
        return
    for name, v in values.items():
        if v is None or not isinstance(v, int | float | np.floating | np.integer) or not math.isfinite(v):
            raise InputError(where, f"{name}={v!r} is not a finite number")


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float

    def __post_init__(self):
        _finite("pose", x=self.x, y=self.y, yaw=self.yaw)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.yaw])


@dataclass(frozen=True)
class OdometryIncrement:
    """Wheel odometry between two odometry poses (in the odometry frame), with their stamps [s]."""

    previous: Pose2D
    current: Pose2D
    t_previous: float
    t_current: float

    def __post_init__(self):
        _finite("odometry", t_previous=self.t_previous, t_current=self.t_current)
        dt = self.t_current - self.t_previous
        if dt < 0:
            raise InputError("odometry", f"time goes backwards ({self.t_previous:.3f} -> {self.t_current:.3f} s)")
        step = math.hypot(self.current.x - self.previous.x, self.current.y - self.previous.y)
        if step > MAX_ODOM_STEP_M or step > MAX_ODOM_SPEED_M_S * max(dt, 0.05):
            raise InputError("odometry", f"absurd increment: {step:.2f} m in {dt:.3f} s")

    def deltas(self) -> tuple[float, float, float]:
        """(rot1, trans, rot2) of Probabilistic Robotics' odometry motion model (Table 5.6)."""
        dx = self.current.x - self.previous.x
        dy = self.current.y - self.previous.y
        c, s = math.cos(self.previous.yaw), math.sin(self.previous.yaw)
        return motion_deltas(c * dx + s * dy, -s * dx + c * dy, self.current.yaw - self.previous.yaw)


def then_move(dx: float, dy: float, dyaw: float, rot1: float, trans: float,
              rot2: float) -> tuple[float, float, float]:
    """The motion (dx, dy, dyaw), in its start pose's frame, followed by (rot1, trans, rot2).

    The inverse of motion_deltas, composed: how odometry increments accumulate.
    """
    heading = dyaw + rot1
    return dx + trans * math.cos(heading), dy + trans * math.sin(heading), dyaw + rot1 + rot2


def motion_deltas(dx: float, dy: float, dyaw: float) -> tuple[float, float, float]:
    """(rot1, trans, rot2) of a motion (dx, dy, dyaw) given in the frame of its start pose.

    Driving backwards keeps rot1 small: the translation is negative instead of a half turn.
    """
    trans = math.hypot(dx, dy)
    rot1 = math.atan2(dy, dx) if trans > 1e-6 else 0.0
    if abs(rot1) > math.pi / 2 and trans > 1e-6:
        rot1 = wrap(rot1 - math.pi)
        trans = -trans
    return rot1, trans, wrap(dyaw - rot1)


@dataclass(frozen=True)
class Sighting:
    """One QR sign read by the camera, with the noise of each measured quantity."""

    payload: str
    range_m: float
    bearing_rad: float
    range_sigma_m: float
    bearing_sigma_rad: float
    sign_yaw_rad: float | None = None
    sign_yaw_sigma_rad: float = math.radians(10.0)
    yaw_ambiguous: bool = True
    stamp: float = 0.0

    def __post_init__(self):
        where = f"sighting '{self.payload}'" if isinstance(self.payload, str) else "sighting"
        if not isinstance(self.payload, str):
            raise InputError("sighting", f"payload {self.payload!r} is not text")
        _finite(where, range_m=self.range_m, bearing_rad=self.bearing_rad, range_sigma_m=self.range_sigma_m,
                bearing_sigma_rad=self.bearing_sigma_rad, sign_yaw_sigma_rad=self.sign_yaw_sigma_rad,
                stamp=self.stamp)
        if self.sign_yaw_rad is not None:
            _finite(where, sign_yaw_rad=self.sign_yaw_rad)
        if not MIN_SIGHTING_RANGE_M <= self.range_m <= MAX_SIGHTING_RANGE_M:
            raise InputError(where, f"range_m={self.range_m} outside [{MIN_SIGHTING_RANGE_M}, {MAX_SIGHTING_RANGE_M}]")
        if abs(self.bearing_rad) > math.pi:
            raise InputError(where, f"bearing_rad={self.bearing_rad} outside [-pi, pi]")
        if self.sign_yaw_rad is not None and abs(self.sign_yaw_rad) > math.pi:
            raise InputError(where, f"sign_yaw_rad={self.sign_yaw_rad} outside [-pi, pi]")
        for name, (lo, hi) in SIGMA_BOUNDS.items():
            if not lo <= getattr(self, name) <= hi:
                raise InputError(where, f"{name}={getattr(self, name)} outside [{lo:g}, {hi:g}]")
        if not isinstance(self.yaw_ambiguous, bool | np.bool_):
            raise InputError(where, f"yaw_ambiguous={self.yaw_ambiguous!r} is not true or false")

    @property
    def flipped_yaw_rad(self) -> float | None:
        """The other planar solution's sign yaw (IPPE's ambiguity): the one read reflected about the line of
        sight, 2 bearing - yaw (a sign facing straight along it, yaw = bearing, is its own flip); -yaw only for a
        sign dead ahead."""
        return None if self.sign_yaw_rad is None else wrap(2.0 * self.bearing_rad - self.sign_yaw_rad)


@functools.lru_cache(maxsize=16)
def _beam_directions(angle_min: float, angle_increment: float, beams: int):
    """A scan's beam angles (wrapped) and their cos and sin, read-only: a lidar sends the same ones every scan."""
    angles = wrap(angle_min + angle_increment * np.arange(beams))
    out = (angles, np.cos(angles), np.sin(angles))
    for a in out:
        a.flags.writeable = False
    return out


@dataclass(frozen=True)
class Scan:
    """A planar lidar scan in the robot frame (base_link): beam i at ``angle_min + i * angle_increment``, left
    positive. Ranges that are infinite mean no return within ``max_range_m``; NaN (no reading) beams are ignored."""

    angle_min: float
    angle_increment: float
    ranges: np.ndarray
    max_range_m: float
    stamp: float = 0.0

    def __post_init__(self):
        _finite("scan", angle_min=float(self.angle_min), angle_increment=float(self.angle_increment),
                max_range_m=float(self.max_range_m), stamp=float(self.stamp))
        r = np.asarray(self.ranges, float).ravel()
        if not 1 <= len(r) <= MAX_SCAN_BEAMS:
            raise InputError("scan", f"{len(r)} beams (1 to {MAX_SCAN_BEAMS} accepted)")
        if not 0 < self.max_range_m <= 100.0 or not 0 < abs(self.angle_increment) <= math.pi:
            raise InputError("scan", f"max range {self.max_range_m} m / increment {self.angle_increment} rad")
        angles, cos, sin = _beam_directions(float(self.angle_min), float(self.angle_increment), len(r))
        r, px, py = kernels.scan_returns(r, float(self.max_range_m), cos, sin)  # (inf: max range; < 0: NaN)
        object.__setattr__(self, "ranges", r)
        object.__setattr__(self, "_angles", angles)
        object.__setattr__(self, "_points", (px, py))  # the returns, as points in the robot frame
        object.__setattr__(self, "_free_along", {})

    def clearances(self, rel_angles, half_width: float = 0.06) -> np.ndarray:
        """The nearest return within +-half_width of each angle (robot frame), max_range_m where there is none."""
        a = np.atleast_1d(np.asarray(rel_angles, float))
        d = np.abs(wrap(self._angles[None, :] - a[:, None]))
        near = d <= max(half_width, 0.5 * abs(self.angle_increment) + 1e-9)
        r = np.where(near & np.isfinite(self.ranges)[None, :], self.ranges[None, :], np.inf)
        out = r.min(1)
        return np.where(np.isfinite(out), out, self.max_range_m)

    def clearance(self, rel_angle: float, half_width: float = 0.06) -> float:
        return float(self.clearances([rel_angle], half_width)[0])

    @property
    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """The returns (finite, short of max_range_m) as x and y arrays in the robot frame."""
        return self._points

    def free_along(self, rel_angles, half_width_m: float) -> np.ndarray:
        """How far the robot can drive along each direction (robot frame): the nearest return inside the band
        of +-half_width_m around that line, ahead of the robot; max_range_m where there is none (read-only:
        kept per question)."""
        # the executor asks each scan the same few questions every step, most often one angle (straight ahead)
        one = isinstance(rel_angles, float | int)
        a = None if one else np.ascontiguousarray(np.atleast_1d(np.asarray(rel_angles, float)))
        key = (float(rel_angles) if one else a.tobytes(), float(half_width_m))
        found = self._free_along.get(key)
        if found is None:
            a = np.array([float(rel_angles)]) if one else a
            if len(self._free_along) >= 32:
                self._free_along.clear()
            px, py = self.points
            found = kernels.free_along(px, py, a, float(half_width_m), float(self.max_range_m))
            found.flags.writeable = False
            self._free_along[key] = found
        return found


@dataclass(frozen=True)
class SignAssociation:
    """Which map sign a sighting is, under the belief that fused it (indices into ``MapModel.signs``)."""

    probability: dict[int, float] = field(default_factory=dict)  # P(the sighting is sign k)
    at_node: dict[int, float] = field(default_factory=dict)  # P(sign k, read from within k's node radius)


@dataclass
class Belief:
    """What an estimator believes: the most likely (node, heading) and everything around it."""

    node: str
    heading: str
    probability: float
    distribution: np.ndarray  # over states, index = node_index * 4 + heading
    state_names: list[str]  # "C/NORTH" per index
    mean: np.ndarray  # (x, y, yaw) of the most likely mode
    covariance: np.ndarray  # 3x3
    effective_sample_size: float
    converged: bool
    global_uncertainty: bool = field(default=False)  # after a put-down, before evidence

    def node_probability(self, node: str | None = None) -> float:
        """Mass of ``node`` (default: the most likely state's) summed over its four headings."""
        names = [n.split("/")[0] for n in self.state_names[::4]]
        if not names:  # a hand-made belief without state names: the top state only
            return float(self.probability) if node in (None, self.node) else 0.0
        i = names.index(node or self.node)
        return float(np.sum(self.distribution[4 * i:4 * i + 4]))

    def as_dict(self, top: int = 5) -> dict:
        order = np.argsort(-self.distribution)[:top]
        return {
            "node": self.node, "heading": self.heading, "probability": round(float(self.probability), 4),
            "converged": bool(self.converged),
            "ess": round(float(ess), 1) if math.isfinite(ess := self.effective_sample_size) else None,  # exact: none
            "mean": [round(float(v), 3) for v in self.mean],
            "std": [round(float(math.sqrt(max(v, 0.0))), 3) for v in np.diag(self.covariance)],
            "top": {self.state_names[i]: round(float(self.distribution[i]), 4) for i in order
                    if self.distribution[i] > 0},
        }

