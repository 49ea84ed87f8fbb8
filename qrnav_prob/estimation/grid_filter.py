"""The exact reference: a histogram (grid Bayes) filter, Markov localisation without sampling.

State: a probability per (heading bin, cell) over the free space, 0.1 m cells
and 76 heading bins (4.7 degrees, the four headings on bin centres) by default.
The same motion and sighting models as the particle filter, on the grid:

- motion shifts each heading slice by its own translation. Sub-cell remainders
  are carried per slice (and the rotation remainder globally) instead of being
  interpolated, so repeated small steps do not smear the belief; the motion
  noise is applied as a Gaussian blur along and across each slice's step (the
  odometry model's spreads) once its accumulated variance is worth half a cell,
  and in heading once worth half a bin (the heading resolution is its error:
  at 76 bins the cross-track spread grows late, ~half the sampled one after a
  4 m drive; at 148 bins within 20%, tests/estimation/test_grid_filter.py);
- a sighting multiplies every state by the likelihood averaged over each cell
  and bin (Gaussian terms widened by the cell's spread, visibility gates by the
  share of the cell that passes them), computed only near the candidate signs
  (elsewhere it is the misread floor, a constant).

Costly (~0.2 s per update at 0.1 m) but free of sampling error: the oracle in
tests and the limit in experiments. Its own error is resolution: a sighting at
0.5 m pins the robot down to a few cm, finer than 0.1 m cells, and on DIEM the
0.1 m grid is off from a 0.05 m one by up to TV 0.22 (``qrnav bench estimator``
uses 0.05 m as its reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..config import require
from ..records import Belief, Sighting
from ..settings import Settings, param
from .base import Estimator, EstimatorConfig, weighted_pose_stats


@dataclass(frozen=True)
class GridFilterConfig(Settings):
    cell_m: float = param(0.1, "grid cell side", unit="m", lo=0.02, hi=1.0)
    heading_bins: int = param(76, "heading bins (4 more than a multiple of 8: the four headings on bin centres, "
                                  "45 degrees on bin edges)", lo=12)

    def check(self):
        require("grid_filter", "heading_bins", self.heading_bins, self.heading_bins % 8 == 4,
                "must be 4 more than a multiple of 8 (12, 20, ..., 76): the four headings on bin centres and the "
                "45 degree boundaries between them on bin edges")


class GridBayesFilter(Estimator):
    name = "exact"

    def __init__(self, model, rng, config: EstimatorConfig | None = None, grid_config: GridFilterConfig | None = None):
        super().__init__(model, rng, config)
        self.grid = grid_config or GridFilterConfig()
        c = self.grid.cell_m
        free = model.free
        self.nx = int(math.ceil((free.x_max - free.x_min) / c))
        self.ny = int(math.ceil((free.y_max - free.y_min) / c))
        self.K = self.grid.heading_bins
        self.dtheta = 2 * math.pi / self.K
        xs = free.x_min + (np.arange(self.nx) + 0.5) * c
        ys = free.y_min + (np.arange(self.ny) + 0.5) * c
        self.cx, self.cy = np.meshgrid(xs, ys)  # (ny, nx)
        self.free_mask = free.contains(self.cx, self.cy)
        self.free_flat = np.nonzero(self.free_mask.ravel())[0]
        self.offsets = np.zeros((self.K, 2))  # sub-cell position of each slice [m]
        self.heading_offset = 0.0
        self._var_xy = np.zeros(2)  # accumulated, not yet applied, motion variance [m^2]: along, across the step
        self._var_h = 0.0  # [rad^2]
        # cells near each sign (where its likelihood can be non-zero)
        rad = self.config.sighting.max_range_m + c
        fx = self.cx.ravel()[self.free_flat]
        fy = self.cy.ravel()[self.free_flat]
        self._near = [self.free_flat[np.hypot(fx - s.x, fy - s.y) <= rad] for s in model.signs]
        rad = self.config.unseen.range_m + c
        self._near_unseen = [self.free_flat[np.hypot(fx - s.x, fy - s.y) <= rad] for s in model.signs]
        # node index of each free cell for each cardinal heading
        self._node_of = np.stack([model.state_index(fx, fy, np.full(len(fx), model.heading_yaw(h))) // 4
                                  for h in range(4)])
        self.P = np.zeros((self.K, self.ny * self.nx))
        self._go_global(None)

    # -- helpers -----------------------------------------------------------------------------
    def headings(self) -> np.ndarray:
        """Bin centres: the four headings on centres (a robot driving along a corridor is one bin, not two
        diverging at +-half a bin), so the 45 degree boundaries between headings fall on bin edges."""
        return (np.arange(self.K) * self.dtheta + self.heading_offset + np.pi) % (2 * np.pi) - np.pi

    def _normalise(self):
        total = self.P.sum()
        if total <= 0 or not np.isfinite(total):
            self._go_global(None)
            return
        self.P /= total

    def _poses_of(self, flat_cells: np.ndarray) -> np.ndarray:
        """(K * n, 3) poses of every (bin, cell) pair, bin-major."""
        th = self.headings()
        x = self.cx.ravel()[flat_cells][None, :] + self.offsets[:, 0:1]
        y = self.cy.ravel()[flat_cells][None, :] + self.offsets[:, 1:2]
        t = np.broadcast_to(th[:, None], x.shape)
        return np.stack([x.ravel(), y.ravel(), t.ravel()], 1)

    # -- priors --------------------------------------------------------------------------------
    def _go_global(self, lift_pose):
        poses = self._poses_of(self.free_flat)
        dens = self.prior_density(poses, lift_pose).reshape(self.K, -1)
        self.P[:] = 0.0
        self.P[:, self.free_flat] = dens
        self._global_prior = True
        self._normalise()

    def _set_gaussian(self, mean, cov):
        poses = self._poses_of(self.free_flat)
        d = poses - mean
        d[:, 2] = (d[:, 2] + np.pi) % (2 * np.pi) - np.pi
        cov = cov + np.diag([1e-4, 1e-4, 1e-4])
        m = np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d)
        self.P[:] = 0.0
        self.P[:, self.free_flat] = np.exp(-0.5 * m).reshape(self.K, -1)
        self._normalise()
        doubt = self.config.operator_pose_doubt  # the operator's pose is evidence: a share stays anywhere
        if doubt > 0:
            self.P[:, self.free_flat] = (1 - doubt) * self.P[:, self.free_flat] + doubt / self.P[:, self.free_flat].size
        self._global_prior = False
        self._normalise()

    # -- motion -----------------------------------------------------------------------------------
    def _apply_motion(self, rot1, trans, rot2):
        cfg = self.config.motion
        c = self.grid.cell_m
        var_rot1, var_trans, var_rot2 = cfg.variances(rot1, trans, rot2)
        grid = self.P.reshape(self.K, self.ny, self.nx)
        th = self.headings()
        for k in range(self.K):
            move = trans * np.array([math.cos(th[k] + rot1), math.sin(th[k] + rot1)])
            off = self.offsets[k] + move
            shift = np.round(off / c).astype(int)
            self.offsets[k] = off - shift * c
            if shift.any():
                grid[k] = _shifted(grid[k], int(shift[0]), int(shift[1]))
        self.heading_offset += rot1 + rot2
        roll = int(round(self.heading_offset / self.dtheta))
        if roll:
            grid[:] = np.roll(grid, roll, axis=0)
            self.offsets = np.roll(self.offsets, roll, axis=0)
            self.heading_offset -= roll * self.dtheta
        # the odometry model's spread, in each slice's own frame: along the step (the translation's noise) and
        # across it (the first turn's noise over the step), as the particle filter samples it
        self._var_xy += (var_trans, trans**2 * var_rot1)
        self._var_h += var_rot1 + var_rot2
        if self._var_xy.max() >= (0.5 * c) ** 2:
            for k in range(self.K):
                kernel = _oriented_gaussian(th[k], self._var_xy[0] / c**2, self._var_xy[1] / c**2)
                grid[k] = cv2.filter2D(grid[k], -1, kernel, borderType=cv2.BORDER_CONSTANT)
            self._var_xy[:] = 0.0
        if self._var_h >= (0.5 * self.dtheta) ** 2:
            grid[:] = _circular_blur(grid, math.sqrt(self._var_h) / self.dtheta)
            self._var_h = 0.0
        grid *= self.free_mask[None, :, :]
        self._normalise()

    # -- sightings ---------------------------------------------------------------------------------
    def _apply_sighting(self, z: Sighting, idx: np.ndarray):
        floor = self.sensor.floor(z)
        # average the likelihood over a cell and a heading bin (uniform: variance c^2/12 along any direction,
        # d^2/12 in heading) and soften the visibility gates the same way
        c, d = self.grid.cell_m, self.dtheta
        inflate = (c * c / 12.0, d * d / 12.0 + c * c / 12.0 / max(z.range_m, 0.3) ** 2, d * d / 12.0)
        near = [self._near[i] for i in idx]
        union = np.unique(np.concatenate(near))
        extra = np.zeros((self.K, len(union)))
        for sign_i, cells in zip(idx, near, strict=True):
            if len(cells) == 0:
                continue
            poses = self._poses_of(cells)
            rows, _, lik = self.sensor.pair_likelihoods(poses, z, np.array([sign_i]), inflate, (c, d))
            l_s = np.bincount(rows, lik, len(poses)).reshape(self.K, -1)
            extra[:, np.searchsorted(union, cells)] += l_s
        self._evidence = floor + float((self.P[:, union] * extra).sum())  # P sums to 1
        self.P *= floor
        self.P[:, union] += self.P[:, union] * (extra / floor)
        self._global_prior = False
        self._normalise()

    def _apply_unseen(self, window) -> None:
        """Negative information at every (bin, cell) near a tested sign, at the cell's centre.

        Silence makes a global belief non-uniform; it stays "global" (no sighting since the put-down).
        """
        counts = np.zeros((self.K, self.P.shape[1]))
        tested = np.nonzero(window.tested)[0]
        for sign_i in tested:
            cells = self._near_unseen[sign_i]
            if len(cells) == 0:
                continue
            poses = self._poses_of(cells)
            one = np.zeros_like(window.tested)
            one[sign_i] = True
            n = self.unseen.counts(poses, type(window)(one, window.reach_m)).reshape(self.K, -1)
            counts[:, cells] += n
        if not counts.any():
            return
        self.P *= np.exp(counts * self.unseen.log_miss)
        self._normalise()

    def _apply_scan(self, scan) -> None:
        """The scan's fit at every (bin, cell) holding mass; the rest (below 1e-9 of the peak) takes the lowest
        factor found, so that no state gains by not being looked at."""
        live = np.nonzero(self.P.max(0) > 1e-9 * self.P.max())[0]
        if len(live) == 0:
            return
        ll = self.scan_model.log_likelihood(self._poses_of(live), scan).reshape(self.K, -1)
        factor = np.exp(ll - ll.max())
        rest = np.ones(self.P.shape[1], bool)
        rest[live] = False
        self.P[:, rest] *= factor.min()
        self.P[:, live] *= factor
        self._normalise()

    @property
    def is_global(self) -> bool:
        return self._global_prior

    # -- belief --------------------------------------------------------------------------------------
    def state_distribution(self) -> np.ndarray:
        pf = self.P[:, self.free_flat]
        card = self.map.heading_of_yaw(self.headings())
        dist = np.zeros(self.map.n_states)
        for h in range(4):
            mass = pf[card == h].sum(0)
            nodes = self._node_of[h]
            ok = nodes >= 0
            dist += np.bincount(nodes[ok] * 4 + h, weights=mass[ok], minlength=self.map.n_states)
        total = dist.sum()
        return dist / total if total > 0 else dist

    def weighted_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """The cells that hold mass (above 1e-9 of the peak), as poses at their centres."""
        mass = self.P[:, self.free_flat]
        bins, cells = np.nonzero(mass > 1e-9 * mass.max())
        th = self.headings()[bins]
        flat = self.free_flat[cells]
        poses = np.stack([self.cx.ravel()[flat] + self.offsets[bins, 0], self.cy.ravel()[flat] + self.offsets[bins, 1],
                          th], 1)
        w = mass[bins, cells]
        return poses, w / w.sum()

    def belief(self) -> Belief:
        dist = self.state_distribution()
        best = int(np.argmax(dist))
        node_i, h = divmod(best, 4)
        card = self.map.heading_of_yaw(self.headings())
        bins = np.nonzero(card == h)[0]
        cells = self.free_flat[self._node_of[h] == node_i]
        w = self.P[np.ix_(bins, cells)]
        if w.sum() > 0:
            th = self.headings()[bins]
            x = self.cx.ravel()[cells][None, :] + self.offsets[bins, 0:1]
            y = self.cy.ravel()[cells][None, :] + self.offsets[bins, 1:2]
            poses = np.stack([x.ravel(), y.ravel(), np.broadcast_to(th[:, None], x.shape).ravel()], 1)
            mean, cov = weighted_pose_stats(poses, w.ravel())
        else:
            mean, cov = np.zeros(3), np.eye(3) * 1e6
        return self._belief_from(dist, mean, cov, float("inf"), self._global_prior)


def _shifted(a: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """a moved by (dx, dy) cells (x = columns, y = rows), zero fill."""
    out = np.zeros_like(a)
    h, w = a.shape
    if abs(dx) >= w or abs(dy) >= h:
        return out
    src_x = slice(max(0, -dx), w - max(0, dx))
    dst_x = slice(max(0, dx), w - max(0, -dx))
    src_y = slice(max(0, -dy), h - max(0, dy))
    dst_y = slice(max(0, dy), h - max(0, -dy))
    out[dst_y, dst_x] = a[src_y, src_x]
    return out


def _oriented_gaussian(direction: float, var_along: float, var_across: float) -> np.ndarray:
    """A normalised Gaussian kernel (cells; rows y, columns x) with these variances along and across
    ``direction``."""
    c, s = math.cos(direction), math.sin(direction)
    rot = np.array([[c, -s], [s, c]])
    cov = rot @ np.diag([max(var_along, 1e-3), max(var_across, 1e-3)]) @ rot.T
    half = max(1, int(math.ceil(3.0 * math.sqrt(max(var_along, var_across)))))
    off = np.arange(-half, half + 1)
    dx, dy = np.meshgrid(off, off)  # kernel[row = dy, column = dx]
    d = np.stack([dx, dy], -1).astype(float)
    kernel = np.exp(-0.5 * np.einsum("...i,ij,...j->...", d, np.linalg.inv(cov), d))
    return kernel / kernel.sum()


def _circular_blur(grid: np.ndarray, sigma_bins: float) -> np.ndarray:
    """Gaussian blur along the (circular) heading axis 0."""
    half = int(math.ceil(3 * sigma_bins))
    offs = np.arange(-half, half + 1)
    kernel = np.exp(-0.5 * (offs / sigma_bins) ** 2)
    kernel /= kernel.sum()
    out = np.zeros_like(grid)
    for o, kv in zip(offs, kernel, strict=True):
        out += kv * np.roll(grid, int(o), axis=0)
    return out
