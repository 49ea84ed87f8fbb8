"""The simulator's compiled kernels (numba): the camera's view of the signs, one frame at a time; the lidar's
rays against the obstacles, and its noise.

``SignView.in_view`` ran ~40 small numpy operations per frame over a few
dozen signs (0.2 ms, the simulator's largest cost); the same arithmetic per
sign in one compiled loop takes a few microseconds. The test holds the two to
the same answers.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from qrnav_prob.kernels import _cell, _wrap


# size: one compiled loop over the signs (numba), each gate a few lines, in the order SignView.in_view checks them
@numba.njit(cache=True)
def signs_in_view(sign_xy, sign_yaw, half_sheet, x, y, yaw, reach, fx, width, height, cam_h, centre_h, max_incidence,
                  raster_flat, r_width, r_height, r_x0, r_y0, r_res, los_step, discs):
    """Per sign: whether the camera at (x, y, yaw) sees its whole sheet with nothing in between, and its range,
    bearing, relative yaw and incidence (``SignView.in_view`` documents the geometry)."""
    n = len(sign_yaw)
    seen = np.zeros(n, np.bool_)
    out = np.zeros((n, 4))
    c, s = math.cos(yaw), math.sin(yaw)
    inv = 1.0 / r_res
    for j in range(n):
        dx, dy = sign_xy[j, 0] - x, sign_xy[j, 1] - y
        r = math.hypot(dx, dy)
        if not (r <= reach and r > 0.05):
            continue
        los = math.atan2(dy, dx)
        incidence = abs(_wrap(sign_yaw[j] - (los + math.pi)))
        if not incidence < max_incidence:
            continue
        rx, ry = -math.sin(sign_yaw[j]), math.cos(sign_yaw[j])
        ok = True
        for side in (-1.0, 1.0):
            ex = sign_xy[j, 0] + side * half_sheet[j] * rx - x
            ey = sign_xy[j, 1] + side * half_sheet[j] * ry - y
            zc = ex * c + ey * s
            xc = -(ey * c - ex * s)
            if not zc > 0.05:
                ok = False
                break
            for hh in (centre_h + half_sheet[j], centre_h - half_sheet[j]):
                yc = -(hh - cam_h)
                u = width / 2 + fx * xc / zc
                v = height / 2 + fx * yc / zc
                if not (u >= 0 and u <= width and v >= 0 and v <= height):
                    ok = False
        if not ok:
            continue
        # the segment camera -> sign centre stays in free space (short of the sign) ...
        tx, ty = x - sign_xy[j, 0], y - sign_xy[j, 1]
        dist = math.hypot(tx, ty)
        end_x = sign_xy[j, 0] + 0.05 * tx / max(dist, 1e-9)
        end_y = sign_xy[j, 1] + 0.05 * ty / max(dist, 1e-9)
        samples = max(int(math.ceil(math.hypot(end_x - x, end_y - y) / los_step)) + 1, 2)
        dt = 1.0 / (samples - 1)
        for k in range(samples):
            t = 1.0 if k == samples - 1 else k * dt
            if not raster_flat[_cell(x + (end_x - x) * t, y + (end_y - y) * t, r_x0, r_y0, inv, r_width, r_height)]:
                ok = False
                break
        # ... and misses every disc (an obstacle)
        for d in range(len(discs)):
            ox, oy, orad = discs[d, 0], discs[d, 1], discs[d, 2]
            t = ((ox - x) * dx + (oy - y) * dy) / max(dist * dist, 1e-12)
            t = min(max(t, 0.0), 1.0)
            if math.hypot(x + t * dx - ox, y + t * dy - oy) < orad:
                ok = False
        if not ok:
            continue
        seen[j] = True
        out[j, 0] = r
        out[j, 1] = _wrap(los - yaw)
        out[j, 2] = _wrap(sign_yaw[j] - yaw - math.pi)
        out[j, 3] = incidence
    return seen, out


@numba.njit(cache=True)
def obstacle_clearances(walls, x, y, cos_a, sin_a, obstacles, max_m):
    """Each ray's free distance (``walls``: to the walls) cut at the first disc it enters: ``SimWorld.clearances``'
    numpy arrays of (ray, disc) pairs in one loop, the same floats. ``obstacles``: (M, 4) of x, y, radius and
    its square (Python's); discs beyond max_m of (x, y) in x or y are left out, as there."""
    out = walls.copy()
    for k in range(len(obstacles)):
        r = obstacles[k, 2]
        if not (abs(obstacles[k, 0] - x) < max_m + r and abs(obstacles[k, 1] - y) < max_m + r):
            continue
        ox, oy, r2 = obstacles[k, 0] - x, obstacles[k, 1] - y, obstacles[k, 3]
        centre2 = ox**2 + oy**2
        for i in range(len(out)):
            along = ox * cos_a[i] + oy * sin_a[i]
            gap = r2 - (centre2 - along**2)
            if along > 0 and gap > 0:
                out[i] = min(out[i], max(0.0, along - math.sqrt(gap)))
    return out


@numba.njit(cache=True)
def lidar_noise(ranges, max_m, sigma_m, sigma_share, dropout, normals, uniforms):
    """``lidar.noisy_ranges``' arithmetic on its draws (``normals`` then ``uniforms``, one per beam): the numpy
    expressions' floats, beam by beam, without their temporaries."""
    out = np.empty(len(ranges))
    for i in range(len(ranges)):
        r = ranges[i]
        returned = r < max_m
        noise = normals[i] * (sigma_m + sigma_share * (r if returned else 0.0))
        out[i] = min(max(r + noise, 0.0), max_m) if returned else math.inf
        if uniforms[i] < dropout:
            out[i] = math.nan
    return out
