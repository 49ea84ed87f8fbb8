"""Negative information: a sign a hypothesis says the camera should read, and the camera did not read.

A window of camera frames taken at about one pose (no more than the
estimators' update_min_d / update_min_a of motion across them), in which no
payload of sign k was read, multiplies the weight of every hypothesis that
should have read k by (1 - detect_probability). "Should have read" is a
confident view, tighter than the sighting gates: in the field of view with a
margin, near head-on, between a near and a far range where the profile's
reader decodes almost every frame, and nearer still while the robot turns
(motion blur: the reach is ``blur_reach_m_rad_s / |turn rate|``). Windows are
spaced by ``spacing_m`` / ``spacing_rad`` of motion, so that one occluded sign
seen from one place counts once, not once per frame.

What the windows leave out, by design: a payload read in the last
``read_memory_frames`` frames exempts every sign with that payload (a
reading that flickers is not evidence against it); frames during a fast turn
do not count; nothing is applied while the robot stands still (a person in
front of the camera would otherwise outweigh every sighting).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..angles import wrap
from ..settings import Settings, param
from .visibility import SignVisibility


@dataclass(frozen=True)
class UnseenConfig(Settings):
    """The estimators' negative-information model (``RobotConfig`` fills the ranges from the camera profile)."""

    enabled: bool = param(True, "use the signs the camera did not read as evidence")
    # the simulated world reads 981 of 981 (tb4-720p) and 257 of 259 (vga) such signs (tools/unseen_detection.py,
    # DIEM 40 trials seed 5); below that because a robot's windows are not independent: a person standing in
    # front of a sign hides it from every nearby view
    detect_probability: float = param(0.9, "chance that a window of frames reads a sign in the confident view "
                                           "(occlusions and misses included)", lo=0.0, hi=0.99)
    range_m: float = param(4.0, "confident view: farthest range, the robot still", unit="m", lo=0.1, hi=30.0)
    min_range_m: float = param(0.9, "... nearest range (nearer, a code overflows the frame)", unit="m", lo=0.0,
                               hi=10.0)
    blur_reach_m_rad_s: float = param(0.55, "... range x turn rate beyond which motion blur stops the reader",
                                      unit="m rad/s", lo=0.01, hi=100.0)
    fov_margin_deg: float = param(5.0, "... degrees inside each edge of the sighting model's field of view",
                                  unit="deg", lo=0.0, hi=45.0)
    incidence_deg: float = param(45.0, "... largest angle between the sign's normal and the line of sight",
                                 unit="deg", lo=1.0, hi=89.0)
    spacing_m: float = param(0.3, "windows at least this much travel apart", unit="m", lo=0.05, hi=10.0)
    spacing_rad: float = param(0.3, "... or this much turn", unit="rad", lo=0.05, hi=6.3)
    min_frames: int = param(3, "frames a window needs, taken at about one pose", lo=1, hi=1000)
    read_memory_frames: int = param(30, "a payload read in this many recent frames is exempt", lo=1, hi=10000)


@dataclass(frozen=True)
class UnseenWindow:
    """One window's evidence: the signs it tests (not read recently) and how far the camera read (turn rate)."""

    tested: np.ndarray  # bool per map sign
    reach_m: float


class UnseenModel:
    """Which signs each of many poses should have read, and the log weight factor of not having read them."""

    def __init__(self, model, half_fov_rad: float, cfg: UnseenConfig):
        self.cfg = cfg
        self.n_signs = len(model.signs)
        half_fov = max(half_fov_rad - math.radians(cfg.fov_margin_deg), math.radians(1.0))
        self.view = SignVisibility(model, cfg.range_m, half_fov, math.radians(cfg.incidence_deg))
        self.log_miss = math.log1p(-cfg.detect_probability)
        self._all = np.arange(self.n_signs, dtype=np.int64)

    def reach(self, turn_rate_rad_s: float) -> float:
        """How far the reader is trusted to decode at this turn rate (0: the frame does not count)."""
        c = self.cfg
        rate = abs(turn_rate_rad_s)
        reach = c.range_m if rate < 1e-6 else min(c.range_m, c.blur_reach_m_rad_s / rate)
        return reach if reach > c.min_range_m else 0.0

    def window(self, exempt: set[int], reach_m: float) -> UnseenWindow | None:
        """A window testing every sign but the exempt ones; None when it tests nothing."""
        tested = np.ones(self.n_signs, bool)
        tested[list(exempt)] = False
        if not tested.any() or reach_m <= 0:
            return None
        return UnseenWindow(tested, float(reach_m))

    def counts(self, poses: np.ndarray, window: UnseenWindow) -> np.ndarray:
        """(N,) number of tested signs each pose should have read."""
        out = np.zeros(len(poses), np.int64)
        if len(poses) == 0:
            return out
        x, y, t = np.ascontiguousarray(np.asarray(poses)[:, :3].T, dtype=np.float32)
        g = self.view.gated_pairs(x, y, t, self._all[window.tested])
        if g is None:
            return out
        near_sq = self.cfg.min_range_m ** 2
        keep = (g.d2 >= near_sq) & (g.d2 <= window.reach_m ** 2)
        if not isinstance(g.visible, float):
            keep &= g.visible
        elif g.visible <= 0:
            return out
        return np.bincount(g.rows[keep], minlength=len(poses))

    def log_factor(self, poses: np.ndarray, window: UnseenWindow) -> np.ndarray:
        """(N,) log of the likelihood of the window's silence at each pose (0 where nothing should be read)."""
        return self.counts(poses, window) * self.log_miss

    def factor(self, poses: np.ndarray, window: UnseenWindow) -> np.ndarray:
        return np.exp(self.log_factor(poses, window))


MAX_VIEWS = 2000  # views remembered since the last put-down or prior (the oldest go first)


class ViewWindows:
    """The bookkeeping of negative information: when a run of frames at one view closes a window, and which views
    were tested already (in the odometry frame since the last prior: a view is tested once).

    The estimator tells it of every motion step applied (``moved``), every frame (``frame``, which returns the
    window to weigh, or None) and every new prior (``forget``).
    """

    def __init__(self, model: UnseenModel, matching):
        self.model = model
        self.cfg = model.cfg
        self._matching = matching  # payload text -> map sign indices it could be
        self.forget()

    def forget(self) -> None:
        """A new place or a new prior: frames so far say nothing about the next window, nor views before."""
        self._recent: list[set[int]] = []  # signs matching the payloads of each recent frame
        self._frames = 0  # frames at the current (last applied) pose
        self._reach = math.inf  # the least reach among them (turn rate)
        self._since = (math.inf, math.inf)  # travel and turn since the last window
        self._pose = (0.0, 0.0, 0.0)  # dead reckoning from the increments (Python floats: per odometry message)
        self._views = np.zeros((0, 3))  # where windows were taken

    def moved(self, rot1: float, trans: float, rot2: float) -> None:
        """Odometry (accumulated: it counts toward the spacing of windows, and moves the dead-reckoned pose)."""
        d, a = self._since
        self._since = (d + abs(trans), a + abs(rot1) + abs(rot2))
        x, y, yaw = self._pose
        yaw += rot1
        self._pose = (x + trans * math.cos(yaw), y + trans * math.sin(yaw), wrap(yaw + rot2))

    def applied(self) -> None:
        """The estimator applied its pending motion: the frames so far were taken elsewhere."""
        self._frames, self._reach = 0, math.inf

    @property
    def looked_here(self) -> bool:
        """Whether min_frames frames were read at the current view (looking longer adds nothing)."""
        return self._frames >= self.cfg.min_frames or self._since == (0.0, 0.0)

    def frame(self, payloads, turn_rate_rad_s: float) -> UnseenWindow | None:
        """One processed frame: the window it closes (at a view not tested before), or None."""
        read: set[int] = set()
        for text in payloads:
            read.update(self._matching(text))
        self._recent.append(read)
        del self._recent[:-self.cfg.read_memory_frames]
        reach = self.model.reach(turn_rate_rad_s)
        if not self.cfg.enabled or reach <= 0:
            self._frames = 0  # a blurred frame breaks the run of frames at one view
            return None
        self._frames += 1
        self._reach = min(self._reach, reach)
        d, a = self._since
        if self._frames < self.cfg.min_frames or (d < self.cfg.spacing_m and a < self.cfg.spacing_rad):
            return None
        window = self.model.window(set().union(*self._recent), self._reach)
        self._since = (0.0, 0.0)
        self._frames, self._reach = 0, math.inf
        if window is None or self._seen_before():
            return None
        self._views = np.vstack([self._views[-(MAX_VIEWS - 1):], self._pose])
        return window

    def _seen_before(self) -> bool:
        """Whether a window was taken at about this view already (within the spacing): the same evidence."""
        if not len(self._views):
            return False
        near = np.hypot(self._views[:, 0] - self._pose[0], self._views[:, 1] - self._pose[1]) < self.cfg.spacing_m
        turned = np.abs(wrap(self._views[:, 2] - self._pose[2])) < self.cfg.spacing_rad
        return bool((near & turned).any())

    def seen_views(self) -> np.ndarray:
        """(K, 3) the views windows were taken at, relative to the robot now (x ahead, y left, yaw)."""
        d = self._views - np.array(self._pose)
        c, s = math.cos(self._pose[2]), math.sin(self._pose[2])
        return np.column_stack([d[:, 0] * c + d[:, 1] * s, d[:, 1] * c - d[:, 0] * s, wrap(d[:, 2])])
