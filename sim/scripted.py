"""Scripted drives for tests and benchmarks: a true pose, odometry, sightings, no controller."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from qrnav_prob.angles import wrap
from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.records import OdometryIncrement, Sighting

from .kinematics import OdometryNoise, WheelOdometry, increment, unicycle_step
from .sensors import SightingNoise, sightings_from


class ScriptedRobot:
    """Drives straight segments and turns on the spot; yields odometry and sightings."""

    def __init__(self, pose, sensor: SightingModel, rng: np.random.Generator,
                 odometry_noise: OdometryNoise = OdometryNoise(), sighting_noise: SightingNoise = SightingNoise(),
                 dt: float = 0.1, speed: float = 0.3, sight_every: int = 5):
        self.pose = np.asarray(pose, float)
        self.sensor = sensor
        self.rng = rng
        self.odom = WheelOdometry(odometry_noise, rng)
        self.sighting_noise = sighting_noise
        self.dt, self.speed, self.sight_every = dt, speed, sight_every
        self.t = 0.0
        self._tick = 0

    def _step(self, v: float, w: float) -> Iterator[OdometryIncrement | Sighting]:
        after = unicycle_step(self.pose, v, w, self.dt)
        o0, o1 = self.odom.measure(self.pose, after)
        yield increment(o0, o1, self.t, self.t + self.dt)
        self.pose = after
        self.t += self.dt
        self._tick += 1
        if self._tick % self.sight_every == 0:
            yield from sightings_from(self.sensor, self.pose, self.rng, self.sighting_noise, self.t)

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
            yield from sightings_from(self.sensor, self.pose, self.rng, self.sighting_noise, self.t)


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
