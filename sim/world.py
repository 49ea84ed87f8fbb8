"""The 2D kinematic world: a TurtleBot4-sized unicycle, walls, obstacles, odometry, a lidar, a camera, kidnaps.

Speeds are clamped to the TurtleBot4's (0.306 m/s, 1.9 rad/s). Walls come
from the map's corridors and obstacles are discs (some moving back and
forth); a step that would hit either is refused and counted as a collision
(the bumper). Obstacles are placed only where the robot can still get past:
every approach point stays reachable from every other in the robot's
configuration space (free space shrunk by its radius and a margin). A
put-down never lands on an obstacle or against a wall. The wheel odometry
drifts as its profile says; the lidar (``sim.lidar``) scans walls and obstacles; the camera
is ``sim.camera``'s (analytic or rendered), with views of its own. The clock
is simulated: a trial runs as fast as the CPU allows.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.defaults import DEFAULT_CAMERA_PROFILE
from qrnav_prob.mapmodel import MapModel
from qrnav_prob.profiles.odometry import load_odometry_profile
from qrnav_prob.records import OdometryIncrement, Scan
from qrnav_prob.settings import Settings, param

from . import kernels
from .kinematics import MAX_SPEED_M_S, MAX_TURN_RAD_S, WheelOdometry, increment, unicycle_step
from .lidar import noisy_ranges, surveyed_walls

ROBOT_RADIUS_M = 0.17  # Create 3 base
PASSAGE_MARGIN_M = 0.08  # a passage must be this much wider than the robot on each side
PUT_DOWN_CLEARANCE_M = 0.30  # a put-down pose keeps this from walls and obstacles
CAMERA_KINDS = ("analytic", "render")


@dataclass(frozen=True)
class WorldConfig(Settings):
    dt_s: float = param(0.1, "simulation step", unit="s", lo=0.0, hi=0.5, lo_open=True)
    camera: str = param("analytic", "analytic: readings from the fitted detection model; render: real frames "
                                    "through the project's reader", choices=CAMERA_KINDS)
    camera_profile: str = param(DEFAULT_CAMERA_PROFILE, "the camera the world has")
    odometry: str = param("drift-5pct", "the world's odometry drift: a profile name or file")
    static_obstacles: int = param(3, "discs that stand still", lo=0, hi=50)
    moving_obstacles: int = param(2, "discs that walk back and forth", lo=0, hi=50)
    obstacle_radius_m: float = param(0.25, "disc radius", unit="m", lo=0.05, hi=2.0)
    scan_hz: float = param(5.0, "lidar scans per second", unit="Hz", lo=0.0, hi=50.0, lo_open=True)
    scan_beams: int = param(180, "beams per scan, all around", lo=8, hi=4096)
    lidar_range_m: float = param(12.0, "lidar range", unit="m", lo=0.5, hi=50.0)
    lidar_sigma_m: float = param(0.01, "lidar range noise, base part (1-sigma)", unit="m", lo=0.0, hi=0.5)
    lidar_sigma_share: float = param(0.01, "... plus this share of the range (RPLIDAR A1: 1% to 3 m, 2% beyond)",
                                     lo=0.0, hi=0.2)
    lidar_dropout: float = param(0.05, "share of beams that return nothing (glass, dark or glossy surfaces)",
                                 lo=0.0, hi=0.9)
    wall_sigma_m: float = param(0.03, "the building's walls off the map's: each corridor corner moved by this "
                                      "much (1-sigma, once per trial); the lidar sees these walls", unit="m",
                                lo=0.0, hi=0.5)
    sign_along_sigma_m: float = param(0.05, "where each printed sign truly is: off its mapped position along its "
                                            "wall by this much (1-sigma; a sign placed by hand against a map of "
                                            "0.05 m cells)", unit="m", lo=0.0, hi=0.5)
    sign_across_sigma_m: float = param(0.02, "... and across its wall (the map's walls are half a cell off)",
                                       unit="m", lo=0.0, hi=0.2)
    sign_yaw_sigma_deg: float = param(2.0, "... and its face turned from the mapped yaw (a wall's direction in a "
                                           "scanned map)", unit="deg", lo=0.0, hi=20.0)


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


def placed_signs(model: MapModel, cfg: WorldConfig, rng: np.random.Generator) -> MapModel:
    """The map as the world has it: every sign off its mapped pose by the placement errors of ``cfg``, drawn
    once per trial. The robot's estimators keep the map's poses, as a robot in a real building does."""
    if cfg.sign_along_sigma_m == 0.0 and cfg.sign_across_sigma_m == 0.0 and cfg.sign_yaw_sigma_deg == 0.0:
        return model
    n = len(model.signs)
    along = rng.normal(0.0, cfg.sign_along_sigma_m, n)
    across = rng.normal(0.0, cfg.sign_across_sigma_m, n)
    turn = rng.normal(0.0, math.radians(cfg.sign_yaw_sigma_deg), n)
    signs = []
    for s, a, c, t in zip(model.signs, along, across, turn, strict=True):
        nx, ny = math.cos(s.yaw), math.sin(s.yaw)  # the face's normal; along the wall is (-ny, nx)
        signs.append(dataclasses.replace(s, x=s.x - a * ny + c * nx, y=s.y + a * nx + c * ny, yaw=wrap(s.yaw + t)))
    return model.with_signs(signs)


class SimWorld:
    def __init__(self, model: MapModel, config: WorldConfig, rng: np.random.Generator, start_pose):
        self.map = model
        self.cfg = config
        self.rng = rng
        self.pose = np.asarray(start_pose, float)
        self.odom = WheelOdometry(load_odometry_profile(_drift_or_name(config.odometry)), rng)
        self.t = 0.0
        self.collisions = 0
        self._in_contact = False
        self.lifted = False
        self.distance_m = 0.0
        self.angular_speed = 0.0
        self._reachable = _ConfigurationSpace(model)
        self.obstacles = self._place_obstacles()
        self._scan_angles = np.linspace(-math.pi, math.pi, config.scan_beams, endpoint=False)
        self._lidar_rng = rng.spawn(1)[0]  # its own stream: the world's draws stay what they were without it
        self.walls = surveyed_walls(model.free, config.wall_sigma_m, self._lidar_rng)
        self._next_scan = 0.0

    # -- obstacles ------------------------------------------------------------------------------
    def _place_obstacles(self) -> list[Obstacle]:
        """Discs in corridors, away from approach points, signs, node centres and the start, never closing a
        passage: every approach point keeps a path to every other one wider than the robot."""
        out: list[Obstacle] = []
        keep_clear = [n.centre for n in self.map.nodes.values()] + [p for n in self.map.nodes.values()
                                                                     for p in n.approach.values()]
        keep_clear += [(s.x, s.y) for s in self.map.signs]
        wanted = self.cfg.static_obstacles + self.cfg.moving_obstacles
        tries = 0
        while len(out) < wanted and tries < 400:
            tries += 1
            x, y = self.map.free.sample(1, self.rng)[0]
            r = self.cfg.obstacle_radius_m
            if min(math.hypot(x - a, y - b) for a, b in keep_clear) < 2.0:
                continue
            if math.hypot(x - self.pose[0], y - self.pose[1]) < 1.5:
                continue
            if not self._reachable.still_connected([(o.x, o.y, o.r) for o in out] + [(x, y, r)]):
                continue
            moving = len(out) >= self.cfg.static_obstacles
            ang = self.rng.uniform(0, 2 * math.pi)
            speed = 0.2 if moving else 0.0
            out.append(Obstacle(x, y, r, speed * math.cos(ang), speed * math.sin(ang), 6.0))
        return out

    def discs(self) -> list[tuple[float, float, float]]:
        return [(o.x, o.y, o.r) for o in self.obstacles]

    # -- the robot ---------------------------------------------------------------------------------
    def blocked(self, x: float, y: float, clearance: float = ROBOT_RADIUS_M) -> bool:
        if not self.map.free.contains_point(x, y):
            return True
        return any(math.hypot(x - o.x, y - o.y) < o.r + clearance for o in self.obstacles)

    def step(self, v: float, w: float) -> OdometryIncrement | None:
        """Advance dt with commanded (v, w); returns the wheel odometry increment (None while lifted)."""
        dt = self.cfg.dt_s
        for o in self.obstacles:
            o.step(dt, self.map.free)
        t0 = self.t
        self.t += dt
        if self.lifted:
            return None
        v = min(max(float(v), -MAX_SPEED_M_S), MAX_SPEED_M_S) if math.isfinite(v) else 0.0
        w = min(max(float(w), -MAX_TURN_RAD_S), MAX_TURN_RAD_S) if math.isfinite(w) else 0.0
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

    def clearances(self, rel_angles: np.ndarray, max_m: float = 3.0) -> np.ndarray:
        """Free distance along yaw + each relative angle (the building's walls and obstacles, grown by nothing)."""
        x, y = float(self.pose[0]), float(self.pose[1])
        a = self.pose[2] + np.asarray(rel_angles, float)
        d = self.walls.clearances(x, y, a, max_m)
        if not self.obstacles:
            return d
        discs = np.array([(o.x, o.y, o.r, o.r**2) for o in self.obstacles])
        return kernels.obstacle_clearances(d, x, y, np.cos(a), np.sin(a), discs, float(max_m))

    def scan_due(self) -> bool:
        if self.lifted or self.t + 1e-9 < self._next_scan:
            return False
        self._next_scan = self.t + 1.0 / self.cfg.scan_hz
        return True

    def scan(self) -> Scan:
        """A lidar scan around the robot in its own frame (base_link), ranges to walls and obstacles (``lidar``)."""
        cfg = self.cfg
        ranges = noisy_ranges(self.clearances(self._scan_angles, cfg.lidar_range_m), cfg.lidar_range_m,
                              cfg.lidar_sigma_m, cfg.lidar_sigma_share, cfg.lidar_dropout, self._lidar_rng)
        return Scan(float(self._scan_angles[0]), float(self._scan_angles[1] - self._scan_angles[0]), ranges,
                    self.cfg.lidar_range_m, self.t)

    # -- kidnaps ----------------------------------------------------------------------------------
    def lift(self) -> None:
        self.lifted = True

    def put_down(self, pose) -> np.ndarray:
        """Put the robot down at ``pose``, or at the nearest pose clear of walls and obstacles; returns where."""
        pose = self.safe_pose(np.asarray(pose, float))
        self.pose = pose
        self.lifted = False
        self._in_contact = False
        return pose

    def safe_pose(self, pose: np.ndarray) -> np.ndarray:
        """``pose``, or the nearest one (same yaw) whose footprint keeps PUT_DOWN_CLEARANCE_M from everything."""
        if self._clear(pose[0], pose[1]):
            return pose
        for radius in np.arange(0.05, 5.0, 0.05):
            for ang in np.linspace(0, 2 * math.pi, max(8, int(2 * math.pi * radius / 0.05)), endpoint=False):
                x, y = pose[0] + radius * math.cos(ang), pose[1] + radius * math.sin(ang)
                if self._clear(x, y):
                    return np.array([x, y, pose[2]])
        raise RuntimeError(f"no free pose within 5 m of {pose[:2]}")

    def _clear(self, x: float, y: float) -> bool:
        if self.blocked(x, y, ROBOT_RADIUS_M + PUT_DOWN_CLEARANCE_M):
            return False
        ring = self.map.free.clearances(x, y, np.linspace(0, 2 * math.pi, 12, endpoint=False), 1.0)
        return bool(ring.min() >= PUT_DOWN_CLEARANCE_M)

    def random_free_pose(self, rng: np.random.Generator):
        while True:
            x, y = self.map.free.sample(1, rng)[0]
            if self._clear(x, y):
                return np.array([x, y, rng.uniform(-math.pi, math.pi)])


def _drift_or_name(value: str):
    """An odometry setting: a number is a drift fraction, anything else a profile name or file."""
    try:
        return float(value)
    except ValueError:
        return value


class _ConfigurationSpace:
    """The robot's free configuration space of a map: where its centre can be, and which places connect."""

    def __init__(self, model: MapModel):
        free = model.free
        self.free = free
        radius_cells = int(math.ceil((ROBOT_RADIUS_M + PASSAGE_MARGIN_M) / free.resolution))
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_cells + 1, 2 * radius_cells + 1))
        self.space = cv2.erode(free.raster.astype(np.uint8), kernel)
        pts = [p for n in model.nodes.values() for p in n.approach.values()]
        self.cells = [self._cell(x, y) for x, y in pts]
        self.base = self._components(self.space)

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        f = self.free
        return (min(max(int((y - f.y_min) / f.resolution), 0), f.height - 1),
                min(max(int((x - f.x_min) / f.resolution), 0), f.width - 1))

    def _components(self, space: np.ndarray) -> list[int]:
        _, labels = cv2.connectedComponents(space, connectivity=8)
        return [int(labels[c]) for c in self.cells]

    def still_connected(self, discs) -> bool:
        """Whether the discs leave a way past each of them wider than the robot, and every approach point its
        way to the others: in the window around each disc, the openings that connected without the discs
        stay connected with them (a corridor with a way around still counts as closed)."""
        space = self.space.copy()
        for x, y, r in discs:
            self._draw(space, x, y, r)
        now = self._components(space)
        groups: dict[int, set] = {}
        for before, after in zip(self.base, now, strict=True):
            if before:
                groups.setdefault(before, set()).add(after)
        if not all(0 not in g and len(g) == 1 for g in groups.values()):
            return False
        return all(self._passes(space, x, y, r) for x, y, r in discs)

    def _draw(self, space: np.ndarray, x: float, y: float, r: float) -> None:
        grown = (r + ROBOT_RADIUS_M + PASSAGE_MARGIN_M) / self.free.resolution
        cy, cx = self._cell(x, y)
        cv2.circle(space, (cx, cy), int(math.ceil(grown)), 0, -1)

    def _passes(self, space: np.ndarray, x: float, y: float, r: float) -> bool:
        f = self.free
        half = int(math.ceil((r + ROBOT_RADIUS_M + PASSAGE_MARGIN_M + 1.5) / f.resolution))
        cy, cx = self._cell(x, y)
        y0, y1, x0, x1 = max(cy - half, 0), min(cy + half + 1, f.height), max(cx - half, 0), min(cx + half + 1, f.width)
        before, after = self.space[y0:y1, x0:x1], space[y0:y1, x0:x1]
        _, lb = cv2.connectedComponents(np.ascontiguousarray(before), connectivity=8)
        _, la = cv2.connectedComponents(np.ascontiguousarray(after), connectivity=8)
        ring = np.zeros(before.shape, bool)
        ring[0, :] = ring[-1, :] = ring[:, 0] = ring[:, -1] = True
        for label in np.unique(lb[ring & (lb > 0)]):
            now = la[ring & (lb == label)]
            if (now == 0).any() and not (now > 0).any():
                continue  # an opening another disc closed outright is that disc's business
            if len(np.unique(now[now > 0])) > 1 or (now == 0).all():
                return False
        return True
