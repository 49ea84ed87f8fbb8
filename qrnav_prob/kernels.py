"""Compiled kernels (numba) for the loops numpy pays too much per call for.

Each one replaces a handful of small numpy operations that a profile showed
dominated by call overhead, not arithmetic: a lidar fan through the free-space
raster, a segment test, the free distance along a direction in a scan. They
compute exactly what the numpy code they replace computed (the tests hold them
to it); ``cache=True`` keeps the compiled code on disk, so a process pays the
compilation once per installation.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _cell(x, y, x0, y0, inv_res, width, height):
    """raster_flat_index for one point: clamped onto the raster (whose border is never free)."""
    fx = min(max((x - x0) * inv_res, 0.0), width - 0.5)
    fy = min(max((y - y0) * inv_res, 0.0), height - 0.5)
    if fx != fx:  # NaN
        fx = 0.0
    if fy != fy:
        fy = 0.0
    return int(fy) * width + int(fx)


@numba.njit(cache=True)
def ray_clearances(raster_flat, width, height, x0, y0, res, x, y, angles, max_m):
    """Free distance from (x, y) along each angle, sampled every ``res`` from 0 (``FreeSpace.clearances``)."""
    out = np.empty(len(angles))
    inv = 1.0 / res
    steps = int(math.ceil(max_m / res - 1e-12))
    for i in range(len(angles)):
        c, s = math.cos(angles[i]), math.sin(angles[i])
        out[i] = max_m
        for k in range(steps):
            d = k * res
            if not raster_flat[_cell(x + c * d, y + s * d, x0, y0, inv, width, height)]:
                out[i] = d
                break
    return out


@numba.njit(cache=True)
def segments_clear(raster_flat, width, height, x0, y0, res, ax, ay, bx, by, samples):
    """Whether each segment a -> b is free at ``samples`` evenly spaced points, ends included."""
    out = np.ones(len(ax), np.bool_)
    inv = 1.0 / res
    dt = 1.0 / (samples - 1)
    for i in range(len(ax)):
        for k in range(samples):
            t = 1.0 if k == samples - 1 else k * dt  # numpy.linspace's points, to the bit
            if not raster_flat[_cell(ax[i] + (bx[i] - ax[i]) * t, ay[i] + (by[i] - ay[i]) * t, x0, y0, inv, width,
                                     height)]:
                out[i] = False
                break
    return out


@numba.njit(cache=True)
def free_along(px, py, angles, half_width, max_range):
    """Per direction: the nearest return (px, py, robot frame) ahead inside a band of +-half_width (``Scan``)."""
    out = np.full(len(angles), max_range)
    for i in range(len(angles)):
        c, s = math.cos(angles[i]), math.sin(angles[i])
        best = max_range
        for j in range(len(px)):
            forward = px[j] * c + py[j] * s
            if forward > 0.0 and forward < best and abs(py[j] * c - px[j] * s) < half_width:
                best = forward
        out[i] = best
    return out


@numba.njit(cache=True, inline="always")
def _segment(axis, v):
    """searchsorted(axis, v, 'right') - 1, clipped to [0, len - 2]: the interval of v on an ascending axis."""
    i = 0
    while i < len(axis) and axis[i] <= v:
        i += 1
    return min(max(i - 1, 0), len(axis) - 2)


@numba.njit(cache=True, inline="always")
def _bilinear(grid, xs, ys, x, y):
    i, j = _segment(xs, x), _segment(ys, y)
    tx = (x - xs[i]) / (xs[i + 1] - xs[i])
    ty = (y - ys[j]) / (ys[j + 1] - ys[j])
    return ((1 - tx) * (1 - ty) * grid[i, j] + tx * (1 - ty) * grid[i + 1, j]
            + (1 - tx) * ty * grid[i, j + 1] + tx * ty * grid[i + 1, j + 1])


@numba.njit(cache=True)
def rate_table(log_ppm, incidence, speed, rate, ppm, inc, sp):
    """Measured decode rates interpolated (``profiles.detection.RateTable``): bilinear in log px per module and
    incidence on each turn rate's grid, linear between turn rates, clamped to the grid."""
    out = np.empty(len(ppm))
    for n in range(len(ppm)):
        lp = min(max(math.log(max(ppm[n], 1e-3)), log_ppm[0]), log_ppm[-1])
        a = min(max(abs(inc[n]), incidence[0]), incidence[-1])
        w = min(max(abs(sp[n]), speed[0]), speed[-1])
        if len(speed) == 1:
            out[n] = _bilinear(rate[0], log_ppm, incidence, lp, a)
            continue
        j = _segment(speed, w)
        t = (w - speed[j]) / (speed[j + 1] - speed[j])
        out[n] = ((1 - t) * _bilinear(rate[j], log_ppm, incidence, lp, a)
                  + t * _bilinear(rate[j + 1], log_ppm, incidence, lp, a))
    return out


@numba.njit(cache=True)
def _grown(a, size):
    out = np.empty(size, a.dtype)
    out[: len(a)] = a
    return out


@numba.njit(cache=True)
def gate_pairs(x, y, cos_t, sin_t, sx, sy, nx, ny, sign_ids, max_range_sq, tan_half_fov, cos_readable_sq,
               los_x0, los_y0, los_res, los_width, los_height, los_origin_x, los_origin_y, los_size, los_windows):
    """The (pose, sign) pairs that pass the hard view gates (``visibility.SignVisibility.gated_pairs``), in
    pose-major order: (rows, position among the signs, d2, forward u, left v, along-normal w, line of sight).

    Poses as float32 columns with their yaw's cos / sin; signs as float32 positions and normals, with their map
    indices for the line-of-sight windows (one window per sign, ``mapindex.SignLineOfSight``).
    """
    n, k = len(x), len(sx)
    cap = min(n * k, 2 * n + 64)  # a pose sees a sign or two: grown (doubled) in the rare case it sees more
    rows = np.empty(cap, np.int64)
    kj = np.empty(cap, np.int64)
    d2s = np.empty(cap, np.float32)
    us = np.empty(cap, np.float32)
    vs = np.empty(cap, np.float32)
    ws = np.empty(cap, np.float32)
    vis = np.empty(cap, np.bool_)
    m = 0
    inv = 1.0 / los_res
    for i in range(n):
        for j in range(k):
            dx = sx[j] - x[i]
            dy = sy[j] - y[i]
            d2 = dx * dx + dy * dy
            if not d2 <= max_range_sq:
                continue
            u = dx * cos_t[i] + dy * sin_t[i]
            if not u > 0:
                continue
            v = dy * cos_t[i] - dx * sin_t[i]
            if not abs(v) <= tan_half_fov * u:
                continue
            w = -(dx * nx[j] + dy * ny[j])
            if not (w > 0 and w * w >= cos_readable_sq * d2):
                continue
            cell = _cell(x[i], y[i], los_x0, los_y0, inv, los_width, los_height)
            iy, ix = cell // los_width, cell % los_width
            lx = ix - los_origin_x[sign_ids[j]]
            ly = iy - los_origin_y[sign_ids[j]]
            seen = False
            if 0 <= lx < los_size and 0 <= ly < los_size:
                seen = los_windows[sign_ids[j], ly, lx]
            if m == cap:
                cap *= 2
                rows, kj, d2s = _grown(rows, cap), _grown(kj, cap), _grown(d2s, cap)
                us, vs, ws, vis = _grown(us, cap), _grown(vs, cap), _grown(ws, cap), _grown(vis, cap)
            rows[m], kj[m], d2s[m], us[m], vs[m], ws[m], vis[m] = i, j, d2, u, v, w, seen
            m += 1
    return rows[:m], kj[:m], d2s[:m], us[:m], vs[:m], ws[:m], vis[:m]


@numba.njit(cache=True)
def group_moments(x, y, t, sin_t, cos_t, weights, groups, k):
    """Per group: weighted mass, count, mean (circular in yaw from the given sin / cos) and covariance (yaw
    residuals wrapped) in two passes over the particles (``estimation.modes.moments``)."""
    mass = np.zeros(k)
    count = np.zeros(k, np.int64)
    sx, sy, ss, sc = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k)
    for i in range(len(x)):
        g = groups[i]
        w = weights[i] + 1e-300
        mass[g] += w
        count[g] += 1
        sx[g] += w * x[i]
        sy[g] += w * y[i]
        ss[g] += w * sin_t[i]
        sc[g] += w * cos_t[i]
    mean = np.zeros((k, 3))
    for g in range(k):
        inv = 1.0 / max(mass[g], 1e-300)
        mean[g, 0] = sx[g] * inv
        mean[g, 1] = sy[g] * inv
        mean[g, 2] = math.atan2(ss[g], sc[g])
    cov = np.zeros((k, 3, 3))
    for i in range(len(x)):
        g = groups[i]
        w = weights[i] + 1e-300
        d0 = x[i] - mean[g, 0]
        d1 = y[i] - mean[g, 1]
        a = t[i] - mean[g, 2]
        d2 = a - 2.0 * math.pi * math.floor((a + math.pi) * (1.0 / (2.0 * math.pi)))
        cov[g, 0, 0] += w * d0 * d0
        cov[g, 0, 1] += w * d0 * d1
        cov[g, 0, 2] += w * d0 * d2
        cov[g, 1, 1] += w * d1 * d1
        cov[g, 1, 2] += w * d1 * d2
        cov[g, 2, 2] += w * d2 * d2
    for g in range(k):
        inv = 1.0 / max(mass[g], 1e-300)
        for a in range(3):
            for b in range(a, 3):
                cov[g, a, b] *= inv
                cov[g, b, a] = cov[g, a, b]
    return mass, count, mean, cov
