"""The 2D kinematic world: a TurtleBot4-sized unicycle, walls, obstacles, odometry, a camera, kidnaps.

Speeds are clamped to the TurtleBot4's (0.306 m/s, 1.9 rad/s). Walls come from
the map's corridors and obstacles are discs (some moving back and forth); a
step that would hit either is refused and counted as a collision. The clock
is simulated: a trial runs as fast as the CPU allows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qrnav_prob.config import require
from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.mapmodel import MapModel
from qrnav_prob.perception.camera import OAKD_RGB
from qrnav_prob.perception.decode import SignReader
from qrnav_prob.perception.geometry import sighting_from_corners
from qrnav_prob.perception.render import REALISTIC, CameraRenderer, code_modules
from qrnav_prob.perception.sighting_model import AnalyticSightingModel
from qrnav_prob.records import OdometryIncrement, Sighting

from .kinematics import MAX_SPEED_M_S, MAX_TURN_RAD_S, OdometryNoise, WheelOdometry, increment, unicycle_step

ROBOT_RADIUS_M = 0.17  # Create3 base


@dataclass(frozen=True)
class WorldConfig:
    dt_s: float = 0.1
    camera_hz: float = 5.0
    camera: str = "analytic"  # or "render": real frames through the project's reader
    odometry: OdometryNoise = field(default_factory=OdometryNoise)
    static_obstacles: int = 3
    moving_obstacles: int = 2
    obstacle_radius_m: float = 0.25

    def __post_init__(self):
        require("world", "dt_s", self.dt_s, 0 < self.dt_s <= 0.5, "must be in (0, 0.5]")
        require("world", "camera_hz", self.camera_hz, 0 < self.camera_hz <= 30, "must be in (0, 30]")
        require("world", "camera", self.camera, self.camera in ("analytic", "render"), "analytic or render")
        require("world", "static_obstacles", self.static_obstacles, self.static_obstacles >= 0, "must be >= 0")
        require("world", "moving_obstacles", self.moving_obstacles, self.moving_obstacles >= 0, "must be >= 0")


@dataclass
class Obstacle:
    x: float
    y: float
    r: float
    vx: float = 0.0
    vy: float = 0.0
    span_s: float = 0.0  # moving ones reverse every span_s
    clock: float = 0.0

    def step(self, dt: float, free) -> None:
        if self.vx == 0 and self.vy == 0:
            return
        self.clock += dt
        if self.clock >= self.span_s or not free.contains_point(self.x + self.vx * dt, self.y + self.vy * dt):
            self.vx, self.vy, self.clock = -self.vx, -self.vy, 0.0
        self.x += self.vx * dt
        self.y += self.vy * dt


class SimWorld:
    def __init__(self, model: MapModel, config: WorldConfig, rng: np.random.Generator, start_pose):
        self.map = model
        self.cfg = config
        self.rng = rng
        self.pose = np.asarray(start_pose, float)
        self.odom = WheelOdometry(config.odometry, rng)
        self.t = 0.0
        self.collisions = 0
        self._in_contact = False
        self.lifted = False
        self.distance_m = 0.0
        self.sensor = SightingModel(model)
        self.obstacles = self._place_obstacles()
        self._next_frame = 0.0
        self.angular_speed = 0.0
        if config.camera == "analytic":
            self.camera_model = AnalyticSightingModel.load()
        else:
            self.renderer = CameraRenderer(model, OAKD_RGB)
            self.reader = SignReader()
            self.degradation = REALISTIC
            self.intrinsics = OAKD_RGB

    # -- obstacles ------------------------------------------------------------------------------
    def _place_obstacles(self) -> list[Obstacle]:
        """Discs in corridors, away from approach points, signs and node centres (a robot must get through)."""
        out = []
        keep_clear = [n.centre for n in self.map.nodes.values()] + [p for n in self.map.nodes.values()
                                                                     for p in n.approach.values()]
        keep_clear += [(s.x, s.y) for s in self.map.signs]
        tries = 0
        while len(out) < self.cfg.static_obstacles + self.cfg.moving_obstacles and tries < 2000:
            tries += 1
            x, y = self.map.free.sample(1, self.rng)[0]
            r = self.cfg.obstacle_radius_m
            if min(math.hypot(x - a, y - b) for a, b in keep_clear) < 2.0:
                continue
            if math.hypot(x - self.pose[0], y - self.pose[1]) < 1.5:
                continue
            if any(math.hypot(x - o.x, y - o.y) < 2.5 for o in out):  # two discs must not seal a corridor
                continue
            # leave a passage: at least 1.0 m of free space beside the disc on one side
            sides = self.map.free.clearances(x, y, np.linspace(0, 2 * math.pi, 8, endpoint=False), 2.0)
            if max(sides) < r + 1.0 or min(sides) < r:
                continue
            moving = len(out) >= self.cfg.static_obstacles
            ang = self.rng.uniform(0, 2 * math.pi)
            speed = 0.2 if moving else 0.0
            out.append(Obstacle(x, y, r, speed * math.cos(ang), speed * math.sin(ang), 6.0))
        return out

    # -- the robot ---------------------------------------------------------------------------------
    def blocked(self, x: float, y: float) -> bool:
        if not self.map.free.contains_point(x, y):
            return True
        return any(math.hypot(x - o.x, y - o.y) < o.r + ROBOT_RADIUS_M for o in self.obstacles)

    def step(self, v: float, w: float) -> OdometryIncrement | None:
        """Advance dt with commanded (v, w); returns the wheel odometry increment (None while lifted)."""
        dt = self.cfg.dt_s
        for o in self.obstacles:
            o.step(dt, self.map.free)
        t0 = self.t
        self.t += dt
        if self.lifted:
            return None
        v = min(max(float(v), -MAX_SPEED_M_S), MAX_SPEED_M_S)
        w = min(max(float(w), -MAX_TURN_RAD_S), MAX_TURN_RAD_S)
        self.angular_speed = w
        new = unicycle_step(self.pose, v, w, dt)
        if abs(v) > 0 and self.blocked(new[0], new[1]):
            if not self._in_contact:
                self.collisions += 1
            self._in_contact = True
            new = unicycle_step(self.pose, 0.0, w, dt)  # bumper: no translation, wheels still turn
        else:
            self._in_contact = False
        o0, o1 = self.odom.measure(self.pose, new)
        self.distance_m += math.hypot(new[0] - self.pose[0], new[1] - self.pose[1])
        self.pose = new
        return increment(o0, o1, t0, self.t)

    def clearance(self, rel_angle: float, max_m: float = 3.0) -> float:
        """A lidar beam: free distance from the robot along yaw + rel_angle (walls and obstacles)."""
        return float(self.clearances(np.array([rel_angle]), max_m)[0])

    def clearances(self, rel_angles: np.ndarray, max_m: float = 3.0) -> np.ndarray:
        """A lidar fan: free distance along yaw + each relative angle (walls and obstacles)."""
        x, y = float(self.pose[0]), float(self.pose[1])
        a = self.pose[2] + np.asarray(rel_angles, float)
        d = self.map.free.clearances(x, y, a, max_m)
        reach = max_m + ROBOT_RADIUS_M
        near = [o for o in self.obstacles if abs(o.x - x) < reach + o.r and abs(o.y - y) < reach + o.r]
        if not near:
            return d
        # every beam against every obstacle in reach (a disc grown by the robot's radius) at once
        obs = np.array([(o.x - x, o.y - y, (o.r + ROBOT_RADIUS_M) ** 2) for o in near])
        dx, dy = np.cos(a)[:, None], np.sin(a)[:, None]
        along = obs[None, :, 0] * dx + obs[None, :, 1] * dy
        perp2 = (obs[:, 0] ** 2 + obs[:, 1] ** 2)[None, :] - along**2
        gap = obs[None, :, 2] - perp2
        hit = (along > 0) & (gap > 0)
        if not hit.any():
            return d
        dist = np.where(hit, np.maximum(0.0, along - np.sqrt(np.maximum(gap, 0.0))), np.inf)
        return np.minimum(d, dist.min(1))

    # -- kidnaps ----------------------------------------------------------------------------------
    def lift(self) -> None:
        self.lifted = True

    def put_down(self, pose) -> None:
        self.pose = np.asarray(pose, float)
        self.lifted = False

    def random_free_pose(self, rng: np.random.Generator):
        while True:
            x, y = self.map.free.sample(1, rng)[0]
            if not self.blocked(x, y) and self.map.free.clearance(x, y, 0.0, 0.3) >= 0.2:
                return np.array([x, y, rng.uniform(-math.pi, math.pi)])

    # -- the camera -------------------------------------------------------------------------------
    def camera_due(self) -> bool:
        if self.lifted or self.t + 1e-9 < self._next_frame:
            return False
        self._next_frame = self.t + 1.0 / self.cfg.camera_hz
        return True

    def sightings(self) -> list[Sighting]:
        if self.cfg.camera == "render":
            return self._rendered_sightings()
        out = []
        m = self.camera_model
        # only signs in range can be seen: the visibility model (field of view, line of sight) runs on those
        d2 = ((self.sensor.sign_xy - self.pose[None, :2]) ** 2).sum(1)
        idx = np.nonzero(d2 <= self.sensor.cfg.max_range_m**2)[0]
        if len(idx) == 0:
            return out
        r, b, y, vis = self.sensor.visibility.expected_pairs(np.repeat(self.pose[None, :], len(idx), 0), idx)
        for j in np.nonzero(vis)[0]:
            s = self.sensor.signs[idx[j]]
            rng_m, bearing, rel_yaw = float(r[j]), float(b[j]), float(y[j])
            incidence = abs((s.yaw - math.atan2(s.y - self.pose[1], s.x - self.pose[0]) - math.pi + math.pi)
                            % (2 * math.pi) - math.pi)
            ppm = m.px_per_module(rng_m, s.size_m, code_modules(s.payload))
            if self.rng.random() > float(m.detection_probability(ppm, incidence, self.angular_speed)):
                continue
            sr = max(m.range_fraction * rng_m, 1e-3)
            out.append(Sighting(s.payload, abs(rng_m + sr * self.rng.standard_normal()),
                                bearing + m.bearing_rad * self.rng.standard_normal(), sr, m.bearing_rad,
                                rel_yaw + m.sign_yaw_rad * self.rng.standard_normal(), m.sign_yaw_rad, True, self.t))
        return out

    def _rendered_sightings(self) -> list[Sighting]:
        frame = self.renderer.render(self.pose, self.rng, self.degradation)
        out = []
        for det in self.reader.decode(frame):
            size = next((s.size_m for s in self.map.signs if s.payload == det.text), 0.2)
            z = sighting_from_corners(det.text, det.corners, self.intrinsics, size, stamp=self.t)
            if z is not None:
                out.append(z)
        return out
