"""The same particle filter written the straightforward way: one Python loop per particle.

Only for `qrnav bench estimator`, as the baseline the vectorised filter is
measured against in the same run. Same motion model, same sighting likelihood
(floor + sum over candidate signs, visibility, Gaussian terms), same
systematic resampling.
"""

from __future__ import annotations

import math

import numpy as np

from qrnav_prob.estimation.likelihood import SightingModel
from qrnav_prob.estimation.motion import MotionModelConfig
from qrnav_prob.records import Sighting


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class LoopParticleFilter:
    def __init__(self, sensor: SightingModel, motion: MotionModelConfig, poses: np.ndarray, rng: np.random.Generator):
        self.sensor = sensor
        self.motion = motion
        self.particles = [list(p) for p in poses]
        self.weights = [1.0 / len(poses)] * len(poses)
        self.rng = rng
        self.free = sensor.map.free

    def predict(self, rot1: float, trans: float, rot2: float) -> None:
        m = self.motion
        sd1 = math.sqrt(m.alpha1 * rot1**2 + m.alpha2 * trans**2)
        sdt = math.sqrt(m.alpha3 * trans**2 + m.alpha4 * (rot1**2 + rot2**2))
        sd2 = math.sqrt(m.alpha1 * rot2**2 + m.alpha2 * trans**2)
        free = self.free
        for i, p in enumerate(self.particles):
            r1 = rot1 + sd1 * self.rng.standard_normal()
            tr = trans + sdt * self.rng.standard_normal()
            r2 = rot2 + sd2 * self.rng.standard_normal()
            h = p[2] + r1
            p[0] += tr * math.cos(h)
            p[1] += tr * math.sin(h)
            p[2] = _wrap(h + r2)
            ix = int((p[0] - free.x_min) // free.resolution)
            iy = int((p[1] - free.y_min) // free.resolution)
            if not (0 <= ix < free.width and 0 <= iy < free.height and free.raster[iy, ix]):
                self.weights[i] = 0.0
        total = sum(self.weights)
        if total <= 0:  # every particle hit a wall: start over, uniform (as the vectorised filter does)
            for p in self.particles:
                ix, iy = self.free._free_cells[int(self.rng.integers(len(self.free._free_cells)))]
                p[0] = free.x_min + (ix + self.rng.random()) * free.resolution
                p[1] = free.y_min + (iy + self.rng.random()) * free.resolution
                p[2] = self.rng.uniform(-math.pi, math.pi)
            self.weights = [1.0 / len(self.particles)] * len(self.particles)
            return
        self.weights = [w / total for w in self.weights]

    def update(self, z: Sighting, idx) -> None:
        s = self.sensor
        sr, sb, sy = s.sigmas(z)
        floor = s.floor(z)
        sight = s.visibility.los
        for i, p in enumerate(self.particles):
            lik = floor
            for j in idx:
                sign = s.signs[j]
                dx, dy = sign.x - p[0], sign.y - p[1]
                r = math.hypot(dx, dy)
                if r > s.cfg.max_range_m:
                    continue
                los = math.atan2(dy, dx)
                b = _wrap(los - p[2])
                if abs(b) > s.half_fov or abs(_wrap(sign.yaw - los - math.pi)) > s.readable:
                    continue
                if not sight.sees_point(j, p[0], p[1]):
                    continue
                e = ((r - z.range_m) / sr) ** 2 + (_wrap(b - z.bearing_rad) / sb) ** 2
                val = math.exp(-0.5 * e) / (2 * math.pi * sr * sb)
                if z.sign_yaw_rad is not None:
                    yaw = _wrap(sign.yaw - p[2] - math.pi)
                    g = 0.5 * (math.exp(-0.5 * (_wrap(yaw - z.sign_yaw_rad) / sy) ** 2)
                               + math.exp(-0.5 * (_wrap(yaw - z.flipped_yaw_rad) / sy) ** 2))
                    val *= g / (math.sqrt(2 * math.pi) * sy)
                lik += val
            self.weights[i] *= lik
        total = sum(self.weights)
        self.weights = [wt / total for wt in self.weights]
        ess = 1.0 / sum(wt * wt for wt in self.weights)
        if ess < 0.5 * len(self.particles):
            self._resample()

    def _resample(self) -> None:
        n = len(self.particles)
        step = 1.0 / n
        u = self.rng.random() * step
        c = self.weights[0]
        i = 0
        out = []
        for k in range(n):
            target = u + k * step
            while target > c and i < n - 1:
                i += 1
                c += self.weights[i]
            out.append(list(self.particles[i]))
        self.particles = out
        self.weights = [step] * n
