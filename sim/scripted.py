"""Scripted drives for tests and benchmarks: a true pose, odometry, sightings, no controller.

The sightings come from the simulator's own camera (``sim.camera``), by default the analytic one on the 640x480
profile reading every sign in view (no chance in detection): a test then sees what the world shows, not what an
estimator's model of the camera would predict.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.mapmodel import MapModel
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.profiles.odometry import OdometryProfile, load_odometry_profile
from qrnav_prob.records import OdometryIncrement, Sighting

from .camera import AnalyticCamera
from .kinematics import WheelOdometry, increment, unicycle_step

SCRIPTED_CAMERA_PROFILE = "vga"
SCRIPTED_ODOMETRY = "drift-2pct"


class ScriptedRobot:
    """Drives straight segments and turns on the spot; yields odometry and sightings."""

    def __init__(self, pose, model: MapModel, rng: np.random.Generator, camera=None,
                 odometry: OdometryProfile | None = None, dt: float = 0.1, speed: float = 0.3, sight_every: int = 5):
        self.pose = np.asarray(pose, float)
        self.map = model
        self.rng = rng
        self.camera = camera or AnalyticCamera(model, load_camera_profile(SCRIPTED_CAMERA_PROFILE), certain=True)
        self.odom = WheelOdometry(odometry or load_odometry_profile(SCRIPTED_ODOMETRY), rng)
        self.dt, self.speed, self.sight_every = dt, speed, sight_every
        self.t = 0.0
        self._tick = 0

    def sightings(self) -> list[Sighting]:
        return [r.sighting for r in self.camera.read(self.pose, 0.0, (), self.rng, self.t)]

    def _step(self, v: float, w: float) -> Iterator[OdometryIncrement | Sighting]:
        after = unicycle_step(self.pose, v, w, self.dt)
        o0, o1 = self.odom.measure(self.pose, after)
        yield increment(o0, o1, self.t, self.t + self.dt)
        self.pose = after
        self.t += self.dt
        self._tick += 1
        if self._tick % self.sight_every == 0:
            yield from self.sightings()

    def turn_to(self, yaw: float) -> Iterator[OdometryIncrement | Sighting]:
        while abs(err := wrap(yaw - self.pose[2])) > 1e-3:
            w = math.copysign(min(1.5, abs(err) / self.dt), err)
            yield from self._step(0.0, w)

    def drive_to(self, x: float, y: float) -> Iterator[OdometryIncrement | Sighting]:
        yield from self.turn_to(math.atan2(y - self.pose[1], x - self.pose[0]))
        while (d := math.hypot(x - self.pose[0], y - self.pose[1])) > 1e-3:
            v = min(self.speed, d / self.dt)
            yield from self._step(v, 0.0)

    def look(self, n: int = 1) -> Iterator[Sighting]:
        for _ in range(n):
            yield from self.sightings()


def feed(estimators, events) -> int:
    """Send scripted events to estimators; returns the number of sightings."""
    n = 0
    for ev in events:
        for est in estimators:
            if isinstance(ev, OdometryIncrement):
                est.predict(ev)
            else:
                est.update(ev)
        n += isinstance(ev, Sighting)
    return n
