# size: independent compiled loops, each held to the numpy code it replaced by tests/test_kernels.py
"""Compiled kernels (numba) for the loops numpy pays too much per call for.

Each one replaces a handful of small numpy operations that a profile showed
dominated by call overhead, not arithmetic: a lidar fan through the free-space
raster, a segment test, the free distance along a direction in a scan. Most
compute exactly what the numpy code they replace computed; the filter's exp,
log, cos and sin are polynomials that vectorise (``_exp``, ``_log_unit32``,
``_cos_sin_turns32``), within an ulp (float64) or a few (float32) of libm's.
The tests hold each to its numpy code, bit for bit or to those bounds.
``cache=True`` keeps the compiled code on disk, so a process pays the
compilation once per installation.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.core import types
from numba.extending import intrinsic

TWO_PI = 2.0 * math.pi
LOG2_E = 1.4426950408889634
LN2_HIGH = 6.93147180369123816490e-01  # ln 2 in two parts (Cody-Waite): k * LN2_HIGH is exact for |k| < 2**11
LN2_LOW = 1.90821492927058770002e-10


def _reinterpret(source, target, name: str):
    """A numba intrinsic reading a ``source`` scalar's IEEE bits as a ``target`` (a register reinterpretation,
    which vectorises, where no numba or numpy scalar operation does it)."""
    def cast(typingctx, value):
        def codegen(context, builder, signature, args):
            return builder.bitcast(args[0], context.get_value_type(target))
        return target(source), codegen
    cast.__name__ = cast.__qualname__ = name
    return intrinsic(cast)


_float_of_bits = _reinterpret(types.int64, types.float64, "_float_of_bits")
_float32_of_bits = _reinterpret(types.int32, types.float32, "_float32_of_bits")
_bits_of_float32 = _reinterpret(types.float32, types.int32, "_bits_of_float32")


@numba.njit(cache=True, inline="always")
def _exp(x):
    """exp(x) within one ulp of libm's (equal to it for ~90% of arguments), 0 below -708 (libm's subnormals):
    2**k e**r with |r| <= ln2 / 2, e**r by its Taylor series to r**13 (truncation < 1e-17). A loop of these
    vectorises (no call, no branch), ~1.5 ns against libm's ~8 ns; and, IEEE operations only, it gives the
    same floats on every x86 machine, whatever its vector width."""
    xc = min(max(x, -708.0), 709.0)
    k = math.floor(xc * LOG2_E + 0.5)
    r = (xc - k * LN2_HIGH) - k * LN2_LOW
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    p = p * r + 1.0
    p = p * r + 1.0
    scaled = p * _float_of_bits((int(k) + 1023) << 52)
    return scaled if x >= -708.0 else 0.0


F32 = np.float32  # (numba keeps float32 arithmetic float32 only where every constant is one)


@numba.njit(cache=True, inline="always")
def _log_unit32(v):
    """log(v) for float32 v in (0, 1], to ~3 float32 ulps: v = m 2**k with m in [sqrt(1/2), sqrt(2)) by its bits,
    log m = 2 atanh(s), s = (m - 1) / (m + 1) (|s| <= 0.172), by its series to s**9. 1 / (m + 1) by Newton from a
    linear guess (a division stops the loop vectorising). No call, no branch: it vectorises, 16 to a register."""
    bits = _bits_of_float32(v)
    k = (bits - np.int32(0x3F3504F3)) >> np.int32(23)  # (the bits of sqrt(1/2))
    m = _float32_of_bits(bits - (k << np.int32(23)))
    d = m + F32(1.0)  # in [1.707, 2.415): the guess is within 3%; three steps take that to 1e-3, 1e-6, 1e-12
    r = F32(0.8284271) - F32(0.1716) * d
    r = r * (F32(2.0) - d * r)
    r = r * (F32(2.0) - d * r)
    r = r * (F32(2.0) - d * r)
    s = (m - F32(1.0)) * r
    s2 = s * s
    p = F32(1.0 / 9.0)
    p = p * s2 + F32(1.0 / 7.0)
    p = p * s2 + F32(1.0 / 5.0)
    p = p * s2 + F32(1.0 / 3.0)
    p = p * s2 + F32(1.0)
    return F32(k) * F32(0.6931471805599453) + F32(2.0) * s * p


@numba.njit(cache=True, inline="always")
def _cos_sin_turns32(t):
    """(cos, sin) of 2 pi t for float32 t in [0, 1), to ~2e-7: the nearest quarter turn q / 4 out, Taylor series
    of the rest (|x| <= pi / 4) to x**10 / x**11, then the quarter-turn rotation by arithmetic on q (selects stop
    the loop vectorising): cos = flip (c or -s), sin = flip (s or c), flip = -1 for q = 2, 3."""
    q = np.floor(F32(4.0) * t + F32(0.5))
    x = (t - F32(0.25) * q) * F32(TWO_PI)
    x2 = x * x
    c = F32(1.0 / 3628800.0)
    c = c * x2 - F32(1.0 / 40320.0)
    c = c * x2 + F32(1.0 / 720.0)
    c = c * x2 - F32(1.0 / 24.0)
    c = c * x2 + F32(0.5)
    c = F32(1.0) - c * x2
    s = F32(-1.0 / 39916800.0)
    s = s * x2 + F32(1.0 / 362880.0)
    s = s * x2 - F32(1.0 / 5040.0)
    s = s * x2 + F32(1.0 / 120.0)
    s = s * x2 - F32(1.0 / 6.0)
    s = (s * x2 + F32(1.0)) * x
    half = np.floor(q * F32(0.5))
    odd = q - F32(2.0) * half  # q mod 2
    flip = F32(1.0) - F32(2.0) * (half - F32(2.0) * np.floor(q * F32(0.25)))  # (q = 4: as q = 0)
    return flip * (c - odd * (c + s)), flip * (s + odd * (c - s))


@numba.njit(cache=True, inline="always")
def _wrap(a):
    """An angle wrapped into [-pi, pi), as ``angles.wrap`` wraps it (np.floor: a float, where math.floor's int64
    round trip would stop a loop vectorising)."""
    return a - TWO_PI * np.floor((a + math.pi) * (1.0 / TWO_PI))


@numba.njit(cache=True, inline="always")
def _column_row(x, y, x0, y0, inv_res, width, height):
    """The raster column and row of one point: clamped onto the raster (whose border is never free)."""
    fx = min(max((x - x0) * inv_res, 0.0), width - 0.5)
    fy = min(max((y - y0) * inv_res, 0.0), height - 0.5)
    if fx != fx:  # NaN
        fx = 0.0
    if fy != fy:
        fy = 0.0
    return int(fx), int(fy)


@numba.njit(cache=True, inline="always")
def _cell(x, y, x0, y0, inv_res, width, height):
    """raster_flat_index for one point (``_column_row``'s cell)."""
    ix, iy = _column_row(x, y, x0, y0, inv_res, width, height)
    return iy * width + ix


RAY_LANES = 16  # rays marched together (``ray_clearances``)


@numba.njit(cache=True)
def ray_clearances(skips_flat, width, height, x0, y0, res, x, y, angles, max_m):
    """Free distance from (x, y) along each angle, sampled every ``res`` from 0 (``FreeSpace.clearances``).

    ``skips_flat`` (``FreeSpace.ray_skips``): 0 on a cell that is not free; on a free one, how many samples a
    ray moves on from it, the ones in between sure to be free. A ray down a corridor tests a few samples, not
    every cell; the first sample not free, and so the distance, are those of the march that tests them all.
    One byte a cell, so the look-ups stay in cache (a second array beside the raster cost its gain). Rays go
    RAY_LANES at a time (a finished ray's lane starts the next), a sample of each in turn: a ray's next look-up
    waits on its last, and between scans the raster is mostly out of cache, so one ray alone would wait on
    memory at every sample; sixteen in turn wait together.
    """
    n = len(angles)
    out = np.full(n, max_m)
    inv = 1.0 / res
    steps = int(math.ceil(max_m / res - 1e-12))
    c = np.empty(RAY_LANES)
    s = np.empty(RAY_LANES)
    k = np.empty(RAY_LANES, np.int64)
    ray = np.empty(RAY_LANES, np.int64)
    lanes = min(RAY_LANES, n)
    for j in range(lanes):
        c[j], s[j], k[j], ray[j] = math.cos(angles[j]), math.sin(angles[j]), 0, j
    following = lanes  # the next ray to start
    while lanes > 0:
        j = 0
        while j < lanes:
            d = k[j] * res
            skip = skips_flat[_cell(x + c[j] * d, y + s[j] * d, x0, y0, inv, width, height)]
            if skip == 0:
                out[ray[j]] = d
            elif k[j] + skip < steps:
                k[j] += skip
                j += 1
                continue
            if following < n:  # this ray is done: the next one takes its lane
                c[j], s[j], k[j], ray[j] = math.cos(angles[following]), math.sin(angles[following]), 0, following
                following += 1
            else:  # ... or, at the end, the last lane
                lanes -= 1
                c[j], s[j], k[j], ray[j] = c[lanes], s[lanes], k[lanes], ray[lanes]
    return out


@numba.njit(cache=True)
def ray_skips(distance):
    """``FreeSpace.ray_skips`` from the framed raster's chessboard distance transform (0 on non-free cells): the
    interior's D - 1 clipped to 1..255 where D > 0, else 0, flat, in one pass (numpy's clip, cast and mask took
    3x the transform on the simulated lidar's 2.2 M cells, once per trial)."""
    height, width = distance.shape[0] - 2, distance.shape[1] - 2
    out = np.empty(height * width, np.uint8)
    for i in range(height):
        for j in range(width):
            d = distance[i + 1, j + 1]
            out[i * width + j] = 0 if d <= 0 else (1 if d <= 2 else (255 if d >= 256 else np.uint8(d - 1)))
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


@numba.njit(cache=True)
def scan_returns(ranges, max_range, cos_beam, sin_beam):
    """A scan's ranges as ``Scan`` keeps them (infinite or beyond max_range: max_range; negative: NaN) and its
    returns (finite, short of max_range) as x and y in the robot frame: the numpy masks' values in one pass."""
    n = len(ranges)
    out = np.empty(n)
    px = np.empty(n)
    py = np.empty(n)
    m = 0
    for i in range(n):
        r = ranges[i]
        if math.isinf(r) or r > max_range:
            r = max_range
        elif r < 0.0:
            r = math.nan
        out[i] = r
        if math.isfinite(r) and r < max_range:
            px[m] = r * cos_beam[i]
            py[m] = r * sin_beam[i]
            m += 1
    return out, px[:m], py[:m]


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


DIRECT_PAIRS = 1 << 20  # up to this many (pose, sign) candidates, room for all of them; beyond, a counting pass


@numba.njit(cache=True, inline="always")
def _view_gate(xi, yi, cos_ti, sin_ti, sxj, syj, nxj, nyj, max_range_sq, tan_half_fov, cos_readable_sq):
    """Whether a sign passes the range, field-of-view and readable-angle gates of a pose: (ok, d2, u, v, w)."""
    dx = sxj - xi
    dy = syj - yi
    d2 = dx * dx + dy * dy
    u = dx * cos_ti + dy * sin_ti
    v = dy * cos_ti - dx * sin_ti
    w = -(dx * nxj + dy * nyj)
    ok = d2 <= max_range_sq and u > 0 and abs(v) <= tan_half_fov * u and w > 0 and w * w >= cos_readable_sq * d2
    return ok, d2, u, v, w


@numba.njit(cache=True, inline="always")
def _raster_cells(x, y, x0, y0, inv_res, width, height):
    """Every pose's column and row (``_column_row``) in one loop with no branch (vectorised): the line-of-sight
    look-ups of the pair loops then cost an integer subtraction, where each pose's clamped float-to-int
    conversion among their branches had cost more than the gates of every pose."""
    n = len(x)
    ix = np.empty(n, np.int64)
    iy = np.empty(n, np.int64)
    for i in range(n):
        ix[i], iy[i] = _column_row(x[i], y[i], x0, y0, inv_res, width, height)
    return ix, iy


@numba.njit(cache=True, inline="always")
def _window_sees_cell(windows, sign, ix, iy, origin_x, origin_y, size):
    """Whether the sign's line-of-sight window (``mapindex.SignLineOfSight``, its corner at the sign's origin)
    marks raster cell (ix, iy) as in sight of it (nothing outside the window is)."""
    lx = ix - origin_x
    ly = iy - origin_y
    return 0 <= lx < size and 0 <= ly < size and windows[sign, ly, lx]


@numba.njit(cache=True, inline="always")
def _in_sight(x, y, sign, x0, y0, inv_res, width, height, origin_x, origin_y, size, windows):
    """Line of sight from (x, y) to a sign: its window of the map index. A loop over the poses of one sign takes
    the poses' cells out of the loop (``_raster_cells``, ``_window_sees_cell``): a third of the time of this
    per-pair look."""
    ix, iy = _column_row(x, y, x0, y0, inv_res, width, height)
    return _window_sees_cell(windows, sign, ix, iy, origin_x[sign], origin_y[sign], size)


@numba.njit(cache=True)
def _count_gated(x, y, cos_t, sin_t, sx, sy, nx, ny, max_range_sq, tan_half_fov, cos_readable_sq):
    m = 0
    for i in range(len(x)):
        for j in range(len(sx)):
            if _view_gate(x[i], y[i], cos_t[i], sin_t[i], sx[j], sy[j], nx[j], ny[j], max_range_sq, tan_half_fov,
                          cos_readable_sq)[0]:
                m += 1
    return m


@numba.njit(cache=True)
def gate_pairs(x, y, cos_t, sin_t, sx, sy, nx, ny, sign_ids, max_range_sq, tan_half_fov, cos_readable_sq,
               los_x0, los_y0, los_res, los_width, los_height, los_origin_x, los_origin_y, los_size, los_windows):
    """The (pose, sign) pairs that pass the hard view gates (``visibility.SignVisibility.gated_pairs``), in
    pose-major order: (rows, position among the signs, d2, forward u, left v, along-normal w, line of sight).

    Poses as float32 columns with their yaw's cos / sin; signs as float32 positions and normals, with their map
    indices for the line-of-sight windows (one window per sign, ``mapindex.SignLineOfSight``). The outputs are
    allocated once, never grown inside the loop: arrays reassigned there cost numba ~4x per pair.
    """
    n, k = len(x), len(sx)
    cap = n * k
    if cap > DIRECT_PAIRS:  # (a grid filter's millions of cells): count first rather than reserve for every pair
        cap = _count_gated(x, y, cos_t, sin_t, sx, sy, nx, ny, max_range_sq, tan_half_fov, cos_readable_sq)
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
            ok, d2, u, v, w = _view_gate(x[i], y[i], cos_t[i], sin_t[i], sx[j], sy[j], nx[j], ny[j], max_range_sq,
                                         tan_half_fov, cos_readable_sq)
            if not ok:
                continue
            seen = _in_sight(x[i], y[i], sign_ids[j], los_x0, los_y0, inv, los_width, los_height, los_origin_x,
                             los_origin_y, los_size, los_windows)
            rows[m] = i
            kj[m] = j
            d2s[m] = d2
            us[m] = u
            vs[m] = v
            ws[m] = w
            vis[m] = seen
            m += 1
    return rows[:m], kj[:m], d2s[:m], us[:m], vs[:m], ws[:m], vis[:m]


@numba.njit(cache=True, inline="always")
def _atan2(y, x):
    """atan2 by a minimax polynomial on [0, 1] and octant folding: error < 1e-7 rad (below float32's), ~1.5 ns
    against libm's ~16 ns, which made a per-pair kernel slower than numpy's float32 arrays. Defined for finite
    inputs (the gates have rejected the rest)."""
    ax, ay = abs(x), abs(y)
    big, small = max(ax, ay), min(ax, ay)
    a = small / big if big > 0.0 else 0.0
    z = a * a
    r = ((((((((-0.0040540580 * z + 0.0218612288) * z - 0.0559098861) * z + 0.0964200441) * z - 0.1390853351) * z
             + 0.1994653599) * z - 0.3332985605) * z + 0.9999993329) * a)
    if ay > ax:
        r = 0.5 * math.pi - r
    if x < 0.0:
        r = math.pi - r
    if y < 0.0:
        r = -r
    return r


@numba.njit(cache=True, inline="always")
def _sighting_errors(r, u, v, cos_t, sin_t, cos_a, sin_a, range_read, inv_sr, inv_sb, cos_b, sin_b):
    """One (pose, sign) pair's squared range and bearing error in sigmas, and its sign-yaw error (rad): the
    part of its Gaussian term without a call or a branch, which the compiler vectorises over poses.

    ``cos_a`` / ``sin_a``: of the sign's yaw - pi - the yaw read; ``cos_b`` / ``sin_b``: of the bearing read;
    ``inv_sr`` / ``inv_sb``: 1 / the range and bearing sigmas. The bearing and yaw errors are one atan2 each of
    rotated vectors (the wrapped difference without a wrap), by ``_atan2``. Scalars only: an array passed in
    costs reference counting per pose, which stops the vectorising.
    """
    bearing_error = _atan2(v * cos_b - u * sin_b, u * cos_b + v * sin_b)
    e = ((r - range_read) * inv_sr) ** 2 + (bearing_error * inv_sb) ** 2
    yaw_error = _atan2(sin_a * cos_t - cos_a * sin_t, cos_a * cos_t + sin_a * sin_t)
    return e, yaw_error


@numba.njit(cache=True, inline="always")
def _straight_term(e, yaw_error, inv_sy, straight):
    """exp(-e/2) of a pair's Gaussian range / bearing (/ sign yaw) error, weighted by the straight solution's
    ``straight`` (without a yaw: 1, with ``inv_sy`` 0); by ``_exp``, so that a loop of these vectorises."""
    return straight * _exp(-0.5 * (e + (yaw_error * inv_sy) ** 2))


@numba.njit(cache=True, inline="always")
def _flipped_term(e, yaw_error, inv_sy, flip, flipped):
    """The other planar solution's term: the sign-yaw error against the yaw read's flip (``flip`` = the yaw
    read - its flip), weighted by ``flipped`` (0 for a yaw the reader decided, or none)."""
    other = _wrap(yaw_error + flip)
    return flipped * _exp(-0.5 * (e + (other * inv_sy) ** 2))


@numba.njit(cache=True)
def sighting_terms(d2, u, v, cos_t, sin_t, kj, cos_a, sin_a, density):
    """The Gaussian term of each gated pair (``SightingModel.pair_likelihoods``): kj indexes cos_a / sin_a.

    ``density``: (range read, 1/range sigma, 1/bearing sigma, cos and sin of the bearing read, 1 to use the yaw,
    1/yaw sigma (0 without one), the yaw read - its planar flip, the straight and the flipped solution's
    weights (1 and 0 without a yaw)).
    """
    range_read, inv_sr, inv_sb, cos_b, sin_b, _, inv_sy, flip, straight, flipped = density
    out = np.empty(len(d2))
    for m in range(len(d2)):
        e, yaw_error = _sighting_errors(math.sqrt(d2[m]), u[m], v[m], cos_t[m], sin_t[m], cos_a[kj[m]],
                                        sin_a[kj[m]], range_read, inv_sr, inv_sb, cos_b, sin_b)
        out[m] = _straight_term(e, yaw_error, inv_sy, straight) + _flipped_term(e, yaw_error, inv_sy, flip, flipped)
    return out


@numba.njit(cache=True, inline="always")
def _seen_from(x, y, cos_t, sin_t, sxj, syj, nxj, nyj, max_range_sq, tan_half_fov, cos_readable_sq, ix, iy, windows,
               sign, origin_x, origin_y, size, ok, seen):
    """The poses that pass one sign's view gates and have it in sight, into ``seen``; returns how many.

    The gates of every pose first, in a loop with no branch (vectorised, ~1 ns a pose), then the line of sight
    (``_window_sees_cell``, on the poses' raster cells ``ix`` / ``iy``) of those that pass. Most poses of a
    cloud near several signs see one of them at most: the terms are then computed for the few that do.
    """
    for i in range(len(x)):
        ok[i] = _view_gate(x[i], y[i], cos_t[i], sin_t[i], sxj, syj, nxj, nyj, max_range_sq, tan_half_fov,
                           cos_readable_sq)[0]
    m = 0
    for i in range(len(x)):
        if ok[i] and _window_sees_cell(windows, sign, ix[i], iy[i], origin_x, origin_y, size):
            seen[m] = i
            m += 1
    return m


@numba.njit(cache=True, inline="always")
def _errors_from(xi, yi, cos_ti, sin_ti, sxj, syj, nxj, nyj, caj, saj, max_range_sq, tan_half_fov, cos_readable_sq,
                 range_read, inv_sr, inv_sb, cos_b, sin_b):
    """One pose's errors for one sign (``_view_gate``'s geometry, then ``_sighting_errors``); scalars only, as
    there."""
    _, d2, u, v, _ = _view_gate(xi, yi, cos_ti, sin_ti, sxj, syj, nxj, nyj, max_range_sq, tan_half_fov,
                                cos_readable_sq)
    return _sighting_errors(math.sqrt(d2), u, v, cos_ti, sin_ti, caj, saj, range_read, inv_sr, inv_sb, cos_b, sin_b)


@numba.njit(cache=True, inline="always")
def _terms_of(seen, m, x, y, cos_t, sin_t, sxj, syj, nxj, nyj, caj, saj, max_range_sq, tan_half_fov,
              cos_readable_sq, density, gathered, term):
    """The Gaussian terms (``density`` as in ``sighting_terms``) of poses ``seen[:m]`` for one sign, into
    ``term[:m]``. Their columns are gathered first into ``gathered`` (4, n): a loop over gathered rows
    vectorises, exps and all (no call and no branch: a loop for a decided yaw, one term, another for an
    ambiguous one, two), where indexing through ``seen`` would not, at ~5x the time."""
    range_read, inv_sr, inv_sb, cos_b, sin_b, _, inv_sy, flip, straight, flipped = density
    gx, gy, gc, gs = gathered[0], gathered[1], gathered[2], gathered[3]
    for q in range(m):
        i = seen[q]
        gx[q], gy[q], gc[q], gs[q] = x[i], y[i], cos_t[i], sin_t[i]
    if flipped > 0.0:
        for q in range(m):
            e, yaw_error = _errors_from(gx[q], gy[q], gc[q], gs[q], sxj, syj, nxj, nyj, caj, saj, max_range_sq,
                                        tan_half_fov, cos_readable_sq, range_read, inv_sr, inv_sb, cos_b, sin_b)
            term[q] = _straight_term(e, yaw_error, inv_sy, straight) + _flipped_term(e, yaw_error, inv_sy, flip,
                                                                                     flipped)
    else:  # (the flipped term would add 0)
        for q in range(m):
            e, yaw_error = _errors_from(gx[q], gy[q], gc[q], gs[q], sxj, syj, nxj, nyj, caj, saj, max_range_sq,
                                        tan_half_fov, cos_readable_sq, range_read, inv_sr, inv_sb, cos_b, sin_b)
            term[q] = _straight_term(e, yaw_error, inv_sy, straight)


@numba.njit(cache=True)
def sighting_likelihood(x, y, cos_t, sin_t, sx, sy, nx, ny, sign_ids, max_range_sq, tan_half_fov, cos_readable_sq,
                        los_x0, los_y0, los_res, los_width, los_height, los_origin_x, los_origin_y, los_size,
                        los_windows, cos_a, sin_a, density, peak, floor):
    """p(z | pose) per pose (``SightingModel.likelihood``): the gates, line of sight and Gaussian terms of every
    candidate sign, summed (``gate_pairs`` then ``sighting_terms`` without the pair arrays; ``density`` as
    there).

    Per sign: the poses that see it (``_seen_from``: the gates, then the line of sight on the poses' raster
    cells, taken once before by ``_raster_cells``), then their terms (``_terms_of``, vectorised: a fifth of the
    time of libm's exp per pose). The same float operations per pose, summed over the signs in the same order,
    as one pass over the pairs.
    """
    n, k = len(x), len(sx)
    out = np.full(n, floor)
    inv = 1.0 / los_res
    total = np.zeros(n)
    term = np.empty(n)
    ok = np.empty(n, np.bool_)
    seen = np.empty(n, np.int64)
    gathered = np.empty((4, n), x.dtype)
    ix, iy = _raster_cells(x, y, los_x0, los_y0, inv, los_width, los_height)
    for j in range(k):
        sid = sign_ids[j]
        m = _seen_from(x, y, cos_t, sin_t, sx[j], sy[j], nx[j], ny[j], max_range_sq, tan_half_fov, cos_readable_sq,
                       ix, iy, los_windows, sid, los_origin_x[sid], los_origin_y[sid], los_size, ok, seen)
        _terms_of(seen, m, x, y, cos_t, sin_t, sx[j], sy[j], nx[j], ny[j], cos_a[j], sin_a[j], max_range_sq,
                  tan_half_fov, cos_readable_sq, density, gathered, term)
        for q in range(m):
            total[seen[q]] += term[q]
    for i in range(n):
        out[i] += peak * total[i]
    return out


@numba.njit(cache=True)
def pairwise_block_sum(a, lo, n):
    """numpy's pairwise summation of a[lo:lo + n] for n <= 128 (``pairwise_sum_DOUBLE``'s leaf: one running sum
    below 8 terms, else eight accumulators), so that a kernel's short sums are the ones ``np.sum`` gives. Not
    recursive: numba cannot load a cached recursive function called from another module."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r = a[lo:lo + 8].copy()
    i = 8
    while i < n - n % 8:
        for j in range(8):
            r[j] += a[lo + i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def pairwise_sum(a, lo, n):
    """numpy's pairwise summation of a[lo:lo + n] for any n: halves (the first a multiple of 8 long) down to
    blocks of at most 128 (``pairwise_block_sum``), added up the same tree. By an explicit stack rather than
    recursion, for the same reason."""
    if n <= 128:
        return pairwise_block_sum(a, lo, n)
    depth = 64  # halving: log2(n / 128) levels, far below 64 for any array
    los = np.empty(depth, np.int64)
    ns = np.empty(depth, np.int64)
    stage = np.zeros(depth, np.int64)  # 0: left half next, 1: right half next, 2: both summed
    left = np.empty(depth)
    los[0], ns[0], top, value = lo, n, 1, 0.0
    while top > 0:
        f = top - 1
        if ns[f] <= 128 or stage[f] == 2:
            value = pairwise_block_sum(a, los[f], ns[f]) if ns[f] <= 128 else left[f] + value
            top -= 1
            if top > 0:  # hand the value to the parent: its left half, or (then summed) its right
                p = top - 1
                if stage[p] == 0:
                    left[p] = value
                stage[p] += 1
            continue
        half = ns[f] // 2
        half -= half % 8
        if stage[f] == 0:
            los[top], ns[top], stage[top] = los[f], half, 0
        else:
            los[top], ns[top], stage[top] = los[f] + half, ns[f] - half, 0
        top += 1
    return value


@numba.njit(cache=True, inline="always")
def _within(dx, dy, radius):
    """hypot(dx, dy) <= radius, by the squares where they are clear of the boundary (hypot costs ~20 ns, the
    squares ~1; their rounding is far inside the margin), by hypot itself within 1e-9 of it."""
    d2 = dx * dx + dy * dy
    r2 = radius * radius
    if d2 <= r2 * (1.0 - 1e-9):
        return True
    if d2 >= r2 * (1.0 + 1e-9):
        return False
    return math.hypot(dx, dy) <= radius


@numba.njit(cache=True)
def sign_responsibilities(x, y, cos_t, sin_t, sx, sy, nx, ny, sign_ids, max_range_sq, tan_half_fov, cos_readable_sq,
                          los_x0, los_y0, los_res, los_width, los_height, los_origin_x, los_origin_y, los_size,
                          los_windows, cos_a, sin_a, density, peak, columns, n_columns, px, py, weights, floor,
                          centre_x, centre_y, radius):
    """Per candidate sign, the sum over poses of the responsibility w_i L_k / (floor + sum_j L_j), and of the same
    where the pose is within the sign's node radius: ``Estimator._associate``'s P(k) and P(k, at its node), with
    the pair terms of ``sighting_likelihood`` (the same two passes; ``columns``: each gated sign's column of the
    S candidates) and numpy's order of sums (pairwise along a row; down the columns row after row, or pairwise
    when there is one), so the floats are the ones the (N, S) pair arrays gave. ``px`` / ``py``: the poses in
    float64, for the node radius."""
    n, k = len(x), len(sx)
    inv = 1.0 / los_res
    lik = np.zeros((n, n_columns))
    term = np.empty(n)
    ok = np.empty(n, np.bool_)
    seen = np.empty(n, np.int64)
    gathered = np.empty((4, n), x.dtype)
    ix, iy = _raster_cells(x, y, los_x0, los_y0, inv, los_width, los_height)
    for j in range(k):
        sid, c = sign_ids[j], columns[j]
        m = _seen_from(x, y, cos_t, sin_t, sx[j], sy[j], nx[j], ny[j], max_range_sq, tan_half_fov, cos_readable_sq,
                       ix, iy, los_windows, sid, los_origin_x[sid], los_origin_y[sid], los_size, ok, seen)
        _terms_of(seen, m, x, y, cos_t, sin_t, sx[j], sy[j], nx[j], ny[j], cos_a[j], sin_a[j], max_range_sq,
                  tan_half_fov, cos_readable_sq, density, gathered, term)
        for q in range(m):
            lik[seen[q], c] = term[q] * peak
    p = np.zeros(n_columns)
    p_near = np.zeros(n_columns)
    column = np.empty(n) if n_columns == 1 else np.empty(0)  # numpy sums an (N, 1) array's column pairwise
    column_near = np.empty(n) if n_columns == 1 else np.empty(0)
    for i in range(n):  # (no row views: a view per pose cost more than the sums)
        if n_columns < 8:  # pairwise_block_sum's running sum, in place
            denominator = 0.0
            for c in range(n_columns):
                denominator += lik[i, c]
        else:
            denominator = pairwise_sum(lik[i], 0, n_columns)
        if denominator == 0.0 and floor > 0.0:  # a pose that sees none: every responsibility 0 (adds nothing)
            if n_columns == 1:
                column[i] = 0.0
                column_near[i] = 0.0
            continue
        denominator += floor
        for c in range(n_columns):
            r = weights[i] * lik[i, c] / denominator
            r_near = r if r != 0.0 and _within(px[i] - centre_x[c], py[i] - centre_y[c], radius) else 0.0
            if n_columns == 1:
                column[i] = r
                column_near[i] = r_near
            else:  # ... and the columns of a wider one row after row
                p[c] += r
                p_near[c] += r_near
    if n_columns == 1:
        p[0] = pairwise_sum(column, 0, n)
        p_near[0] = pairwise_sum(column_near, 0, n)
    return p, p_near


@numba.njit(cache=True)
def pose_choleskys(cov, jitter):
    """Lower Cholesky factors of each (3, 3) ``cov[k] + jitter * I`` (its lower triangle, as numpy's), and
    whether every one is positive definite: numpy's gufunc costs ~15 us a call, even for one matrix."""
    out = np.zeros_like(cov)
    for g in range(cov.shape[0]):
        a00 = cov[g, 0, 0] + jitter
        a11 = cov[g, 1, 1] + jitter
        a22 = cov[g, 2, 2] + jitter
        if not a00 > 0.0:
            return out, False
        l00 = math.sqrt(a00)
        l10 = cov[g, 1, 0] / l00
        l20 = cov[g, 2, 0] / l00
        d1 = a11 - l10 * l10
        if not d1 > 0.0:
            return out, False
        l11 = math.sqrt(d1)
        l21 = (cov[g, 2, 1] - l20 * l10) / l11
        d2 = a22 - l20 * l20 - l21 * l21
        if not d2 > 0.0:
            return out, False
        out[g, 0, 0], out[g, 1, 0], out[g, 2, 0] = l00, l10, l20
        out[g, 1, 1], out[g, 2, 1], out[g, 2, 2] = l11, l21, math.sqrt(d2)
    return out, True


@numba.njit(cache=True)
def position_variances(x, y, w):
    """The weighted variances of x and y (weights summing to 1), E[x^2] - E[x]^2 as ``rivals`` tests them: one
    pass, where four dot products and two squared columns had cost ~5x as much."""
    mx = my = mxx = myy = 0.0
    for i in range(len(x)):
        wx = w[i] * x[i]
        wy = w[i] * y[i]
        mx += wx
        my += wy
        mxx += wx * x[i]
        myy += wy * y[i]
    return mxx - mx * mx, myy - my * my


MOMENT_LANES = 4  # partial sums per group in ``group_moments``


@numba.njit(cache=True, fastmath={"reassoc"})
def state_pose_moments(x, y, t, w, states, state):
    """Weighted mean (circular in yaw, from float32 sines and cosines) and covariance (yaw residuals wrapped)
    of the poses whose ``states`` entry is ``state`` (of every pose when state < 0), and how many: the
    estimate a belief reports, in two passes with no (N,) temporaries. Every pose is visited, the others
    with no weight, and the sums may be reassociated: both passes vectorise (a copy of the state's rows, eight
    columns and two matrix products had cost ~8x as much; partial sums per lane with a branch, 2-6x)."""
    n = 0
    s0 = s1 = s2 = s3 = s4 = 0.0
    for i in range(len(x)):
        inside = state < 0 or states[i] == state
        wi = w[i] if inside else 0.0
        n += inside
        turns = t[i] * (1.0 / TWO_PI)
        c, s = _cos_sin_turns32(F32(turns - np.floor(turns)))
        s0 += wi
        s1 += wi * x[i]
        s2 += wi * y[i]
        s3 += wi * s
        s4 += wi * c
    inv = 1.0 / s0 if s0 > 0 else 0.0
    mx, my, myaw = s1 * inv, s2 * inv, math.atan2(s3, s4)
    a0 = a1 = a2 = a3 = a4 = a5 = 0.0
    for i in range(len(x)):
        wi = w[i] if state < 0 or states[i] == state else 0.0
        d0 = x[i] - mx
        d1 = y[i] - my
        d2 = _wrap(t[i] - myaw)
        a0 += wi * d0 * d0
        a1 += wi * d0 * d1
        a2 += wi * d0 * d2
        a3 += wi * d1 * d1
        a4 += wi * d1 * d2
        a5 += wi * d2 * d2
    mean = np.empty(3)
    mean[0], mean[1], mean[2] = mx, my, myaw
    cov = np.empty((3, 3))
    cov[0, 0], cov[1, 1], cov[2, 2] = a0 * inv, a3 * inv, a5 * inv
    cov[0, 1] = cov[1, 0] = a1 * inv
    cov[0, 2] = cov[2, 0] = a2 * inv
    cov[1, 2] = cov[2, 1] = a4 * inv
    return mean, cov, n


@numba.njit(cache=True)
def group_moments(x, y, t, sin_t, cos_t, weights, groups, k):
    """Per group: weighted mass, count, mean (circular in yaw from the given sin / cos) and covariance (yaw
    residuals wrapped) in two passes over the particles (``estimation.modes.moments``).

    Each group's sums are kept in MOMENT_LANES partial sums, particle i adding to lane i % MOMENT_LANES, then
    added up: a cloud mostly in one group would otherwise wait, at every particle, on the add before (a
    store, a load and an add per sum; ~3x the time).
    """
    lanes = MOMENT_LANES
    acc = np.zeros((k, lanes, 6))  # mass, x, y, sin, cos; then (pass 2) the six covariance terms
    count = np.zeros(k, np.int64)
    for i in range(len(x)):
        g, lane = groups[i], i % lanes
        w = weights[i] + 1e-300
        count[g] += 1
        acc[g, lane, 0] += w
        acc[g, lane, 1] += w * x[i]
        acc[g, lane, 2] += w * y[i]
        acc[g, lane, 3] += w * sin_t[i]
        acc[g, lane, 4] += w * cos_t[i]
    mass = np.zeros(k)
    mean = np.zeros((k, 3))
    for g in range(k):
        total = np.zeros(5)
        for lane in range(lanes):
            for c in range(5):
                total[c] += acc[g, lane, c]
        mass[g] = total[0]
        inv = 1.0 / max(total[0], 1e-300)
        mean[g, 0] = total[1] * inv
        mean[g, 1] = total[2] * inv
        mean[g, 2] = math.atan2(total[3], total[4])
    acc[:] = 0.0
    for i in range(len(x)):
        g, lane = groups[i], i % lanes
        w = weights[i] + 1e-300
        d0 = x[i] - mean[g, 0]
        d1 = y[i] - mean[g, 1]
        d2 = _wrap(t[i] - mean[g, 2])
        acc[g, lane, 0] += w * d0 * d0
        acc[g, lane, 1] += w * d0 * d1
        acc[g, lane, 2] += w * d0 * d2
        acc[g, lane, 3] += w * d1 * d1
        acc[g, lane, 4] += w * d1 * d2
        acc[g, lane, 5] += w * d2 * d2
    cov = np.zeros((k, 3, 3))
    for g in range(k):
        inv = 1.0 / max(mass[g], 1e-300)
        terms = np.zeros(6)
        for lane in range(lanes):
            for c in range(6):
                terms[c] += acc[g, lane, c]
        for c, (a, b) in enumerate(((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
            cov[g, a, b] = cov[g, b, a] = terms[c] * inv
    return mass, count, mean, cov


@numba.njit(cache=True)
def box_muller(raw, rows, cols):
    """(rows, cols) float32 standard normals from PCG64's raw 64-bit draws, by Box-Muller, in one pass.

    Each draw gives two 24-bit uniforms (its low 32-bit half, then its high, each >> 8, as numpy's float32
    uniforms; so draws stay whole for the next caller); the first half of them u give the radii
    sqrt(-2 log(1 - u)), the second the angles. float32 throughout (within a few ulps of the float64 formula);
    ``_log_unit32`` and ``_cos_sin_turns32`` vectorise where libm's log / cos / sin would be a call per value.
    """
    half = len(raw)
    u = np.empty(2 * half, np.float32)
    scale = F32(1.0 / 16777216.0)
    for i in range(half):
        u[2 * i] = F32((raw[i] & np.uint64(0xFFFFFFFF)) >> np.uint64(8)) * scale
        u[2 * i + 1] = F32(raw[i] >> np.uint64(40)) * scale
    out = np.empty(2 * half, np.float32)
    for i in range(half):
        radius = math.sqrt(F32(-2.0) * _log_unit32(F32(1.0) - u[i]))  # u < 1: the log is finite
        c, s = _cos_sin_turns32(u[half + i])
        out[i] = radius * c
        out[half + i] = radius * s
    return out[: rows * cols].reshape(rows, cols)


@numba.njit(cache=True)
def odometry_moves(poses, noise, strata, scales, rot1, trans, rot2, sd_rot1, sd_trans, sd_rot2, out):
    """``motion.sample_motion``'s per-pose part, into ``out`` (N, 3). ``noise``: (3, m) float32 draws, pose i
    taking column ``strata[i]`` (``strata`` empty: column i); ``scales``: (N, 2) distance and turn scale
    errors, or (0, 2).

    Without scales, rot + sd * noise stays float32 (as numpy keeps a Python float with a float32 array), the
    distance too, and so its products with the float32 cos / sin of the direction of travel; with them, the
    float64 of each. A first loop takes each pose's draws (through ``strata``: it does not vectorise), a
    second the trigonometry (``_cos_sin_turns32`` of the direction in turns: it vectorises).
    """
    n = poses.shape[0]
    turns = np.empty(n, np.float32)
    dist = np.empty(n)
    s1, st, s2 = np.float32(sd_rot1), np.float32(sd_trans), np.float32(sd_rot2)
    r1, tr, r2 = np.float32(rot1), np.float32(trans), np.float32(rot2)
    scaled = scales.shape[0] > 0
    for i in range(n):
        c = strata[i] if len(strata) else i
        if scaled:
            turn = 1.0 + scales[i, 1]
            heading = poses[i, 2] + (rot1 * turn + s1 * noise[0, c])
            dist[i] = trans * (1.0 + scales[i, 0]) + st * noise[1, c]
            turn2 = rot2 * turn + s2 * noise[2, c]
        else:
            heading = poses[i, 2] + (r1 + s1 * noise[0, c])
            dist[i] = tr + st * noise[1, c]
            turn2 = r2 + s2 * noise[2, c]
        turn_of = np.float32(heading) * F32(1.0 / TWO_PI)
        turns[i] = turn_of - np.floor(turn_of)
        out[i, 2] = _wrap(heading + turn2)
    if scaled:  # (the test out of the loops: a branch inside stops them vectorising)
        for i in range(n):
            cos_d, sin_d = _cos_sin_turns32(turns[i])
            out[i, 0] = poses[i, 0] + dist[i] * cos_d
            out[i, 1] = poses[i, 1] + dist[i] * sin_d
    else:
        for i in range(n):
            cos_d, sin_d = _cos_sin_turns32(turns[i])
            d = np.float32(dist[i])
            out[i, 0] = poses[i, 0] + d * cos_d
            out[i, 1] = poses[i, 1] + d * sin_d


@numba.njit(cache=True)
def compact_targets(new_states, n_states, is_compact, ranks):
    """The particles ``modes.jitter_modes`` moves, those whose mode (its state; -1 as the last) is compact: their
    indices, modes and noise columns (their ``ranks``, or 0, 1, ... with none given), and every mode's count,
    in one pass (five numpy calls had cost ~3x as much)."""
    n = len(new_states)
    count = np.zeros(n_states + 1, np.int64)
    targets = np.empty(n, np.int64)
    modes = np.empty(n, np.int64)
    columns = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        g = new_states[i] if new_states[i] >= 0 else n_states
        count[g] += 1
        if is_compact[g]:
            targets[m] = i
            modes[m] = g
            columns[m] = ranks[i] if len(ranks) else m
            m += 1
    return targets[:m], modes[:m], columns[:m], count


@numba.njit(cache=True)
def affine_in_free(poses, targets, modes, offsets, factors, v, columns, raster_flat, width, height, x0, y0, res):
    """Per-mode affine moves of ``modes.jitter_modes`` and ``modes.restore_moments``, in place: pose ``targets[t]``
    goes to offset + ``factors[modes[t]]`` (3 x 3) times ``v[:, columns[t]]`` where that stays in free space, then
    every yaw is wrapped. The offset is the pose itself (``offsets`` empty: the kernel's jitter) or
    ``offsets[modes[t]]``. Each row's sum is offset + f0 v0 + f1 v1 + f2 v2 in that order, a zero coefficient
    adding 0 (a loop over rows and columns with a test per coefficient took ~2x the time)."""
    inv = 1.0 / res
    own = len(offsets) == 0
    for t in range(len(targets)):
        i, g, q = targets[t], modes[t], columns[t]
        v0, v1, v2 = v[0, q], v[1, q], v[2, q]
        if own:
            o0, o1, o2 = poses[i, 0], poses[i, 1], poses[i, 2]
        else:
            o0, o1, o2 = offsets[g, 0], offsets[g, 1], offsets[g, 2]
        m0 = o0 + factors[g, 0, 0] * v0 + factors[g, 0, 1] * v1 + factors[g, 0, 2] * v2
        m1 = o1 + factors[g, 1, 0] * v0 + factors[g, 1, 1] * v1 + factors[g, 1, 2] * v2
        m2 = o2 + factors[g, 2, 0] * v0 + factors[g, 2, 1] * v1 + factors[g, 2, 2] * v2
        if raster_flat[_cell(m0, m1, x0, y0, inv, width, height)]:
            poses[i, 0], poses[i, 1], poses[i, 2] = m0, m1, m2
    for i in range(len(poses)):
        poses[i, 2] = _wrap(poses[i, 2])


@numba.njit(cache=True)
def signs_near_box(x, y, sx, sy, reach_sq):
    """Positions k of the signs (sx, sy) within reach of the bounding box of points (x, y): squared gap to the box
    <= reach_sq (``SignVisibility.near``), the box in one pass; none when a point is NaN (numpy's min and max
    propagate it)."""
    if len(x) == 0:
        return np.zeros(0, np.int64)
    lo_x = hi_x = x[0]
    lo_y = hi_y = y[0]
    for i in range(len(x)):
        if x[i] != x[i] or y[i] != y[i]:
            return np.zeros(0, np.int64)
        lo_x, hi_x = min(lo_x, x[i]), max(hi_x, x[i])
        lo_y, hi_y = min(lo_y, y[i]), max(hi_y, y[i])
    out = np.empty(len(sx), np.int64)
    n = 0
    for k in range(len(sx)):
        gap_x = max(max(lo_x - sx[k], sx[k] - hi_x), np.float32(0.0))
        gap_y = max(max(lo_y - sy[k], sy[k] - hi_y), np.float32(0.0))
        if gap_x * gap_x + gap_y * gap_y <= reach_sq:
            out[n] = k
            n += 1
    return out[:n]


@numba.njit(cache=True)
def count_outside(raster_flat, width, height, x0, y0, inv_res, x, y):
    """How many points land on a non-free cell (``FreeSpace.contains``'s look-up): one pass, no index array."""
    n = 0
    for i in range(len(x)):
        if not raster_flat[_cell(x[i], y[i], x0, y0, inv_res, width, height)]:
            n += 1
    return n


@numba.njit(cache=True)
def ranks_within(groups):
    """Each element's rank among those of its group, in array order (``modes.ranks_within``), by counting."""
    out = np.empty(len(groups), np.int64)
    if len(groups) == 0:
        return out
    lo = groups.min()
    counts = np.zeros(groups.max() - lo + 1, np.int64)
    for i in range(len(groups)):
        k = groups[i] - lo
        out[i] = counts[k]
        counts[k] += 1
    return out


@numba.njit(cache=True)
def state_index(x, y, yaw, north_yaw, labels_flat, x0, y0, inv_res, width, height):
    """(node, heading) state per pose (``MapModel.state_index``): the heading nearest the yaw, the node label of
    the pose's cell for that heading (``raster_flat_index``'s clamping), -1 where the label says not free."""
    out = np.empty(len(x), np.int64)
    for i in range(len(x)):
        out[i] = _state_of(x[i], y[i], yaw[i], north_yaw, labels_flat, x0, y0, inv_res, width, height)
    return out


@numba.njit(cache=True, inline="always")
def _state_of(x, y, yaw, north_yaw, labels_flat, x0, y0, inv_res, width, height):
    h = np.int64(np.floor((north_yaw - yaw) * (2.0 / math.pi) + 0.5)) & 3
    node = labels_flat[_cell(x, y, x0, y0, inv_res, width, height) + h * (width * height)]
    return node * 4 + h if node >= 0 else -1


@numba.njit(cache=True)
def state_masses(x, y, yaw, w, north_yaw, labels_flat, x0, y0, inv_res, width, height, n_states):
    """Per pose its state (``state_index``), and per state the weights of its poses summed in pose order
    (``np.bincount``'s sums, the same floats; -1, outside free space, left out): one pass for a belief."""
    states = np.empty(len(x), np.int64)
    mass = np.zeros(n_states)
    for i in range(len(x)):
        s = _state_of(x[i], y[i], yaw[i], north_yaw, labels_flat, x0, y0, inv_res, width, height)
        states[i] = s
        if s >= 0:
            mass[s] += w[i]
    return states, mass


@numba.njit(cache=True)
def scan_log_likelihood(x, y, yaw, px, py, table, x0, y0, inv_res, width, height):
    """Per pose, the sum over returns (px, py: robot frame) of the likelihood field's table at each endpoint
    put in the map frame (``estimation.scan_model``): one pass instead of five (N, B) arrays. Per pose its
    endpoints' cells first, then their values added in return order: with no sum in it, the cells' loop is
    vectorised (half the time of one loop that did both)."""
    n, m = len(x), len(px)
    out = np.empty(n)
    cells = np.empty(m, np.int64)
    for i in range(n):
        c, s = math.cos(yaw[i]), math.sin(yaw[i])
        xi, yi = x[i], y[i]
        for j in range(m):
            cells[j] = _cell(xi + c * px[j] - s * py[j], yi + s * px[j] + c * py[j], x0, y0, inv_res, width, height)
        total = 0.0
        for j in range(m):
            total += table[cells[j]]
        out[i] = total
    return out


@numba.njit(cache=True)
def square_poses(corners, f, cx, cy, half):
    """Both poses of a square code of half-side ``half`` (object corners TL, TR, BR, BL at (-h, h), (h, h),
    (h, -h), (-h, -h) on z = 0) from its four pixel corners, by IPPE's closed form (Collins and Bartoli 2014;
    what OpenCV's SOLVEPNP_IPPE_SQUARE computes, ``perception.geometry``): the homography from the square to
    the normalised corners, its Jacobian at the centre, the two rotations that Jacobian allows (the yaw flip),
    each one's least-squares translation. Returns (ok, rotations (2, 3, 3), translations (2, 3), RMS
    reprojection errors in px per coordinate (2,)); ok is False for corners no homography fits."""
    rots = np.zeros((2, 3, 3))
    ts = np.zeros((2, 3))
    errs = np.full(2, np.inf)
    x = np.empty(4)
    y = np.empty(4)
    for i in range(4):
        x[i] = (corners[i, 0] - cx) / f
        y[i] = (corners[i, 1] - cy) / f
    ok, h = _square_homography(x, y, half)
    if not ok:
        return False, rots, ts, errs
    v0, v1 = h[0, 2], h[1, 2]  # where the centre falls; the Jacobian of the homography there:
    j00, j01 = h[0, 0] - h[2, 0] * v0, h[0, 1] - h[2, 1] * v0
    j10, j11 = h[1, 0] - h[2, 0] * v1, h[1, 1] - h[2, 1] * v1
    rv = _rotation_onto_ray(v0, v1)
    b00, b01 = rv[0, 0] - v0 * rv[2, 0], rv[0, 1] - v0 * rv[2, 1]  # [I | -v] Rv[:, :2]
    b10, b11 = rv[1, 0] - v1 * rv[2, 0], rv[1, 1] - v1 * rv[2, 1]
    det_b = b00 * b11 - b01 * b10
    if not abs(det_b) > 1e-300:
        return False, rots, ts, errs
    a00, a01 = (b11 * j00 - b01 * j10) / det_b, (b11 * j01 - b01 * j11) / det_b  # A = B^-1 J
    a10, a11 = (b00 * j10 - b10 * j00) / det_b, (b00 * j11 - b10 * j01) / det_b
    p, q = a00 * a00 + a01 * a01, a10 * a10 + a11 * a11
    cross = a00 * a10 + a01 * a11
    gamma = math.sqrt(0.5 * (p + q + math.sqrt((p - q) ** 2 + 4.0 * cross * cross)))  # A's largest singular value
    if not gamma > 1e-300:
        return False, rots, ts, errs
    r00, r01, r10, r11 = a00 / gamma, a01 / gamma, a10 / gamma, a11 / gamma
    c00 = 1.0 - r00 * r00 - r10 * r10  # I - R22^T R22 = b b^T
    c01 = -r00 * r01 - r10 * r11
    c11 = 1.0 - r01 * r01 - r11 * r11
    bz0 = math.sqrt(max(c00, 0.0))
    bz1 = math.sqrt(max(c11, 0.0)) * (1.0 if c01 >= 0.0 else -1.0)
    for s in range(2):
        sign = 1.0 if s == 0 else -1.0
        col0 = (r00, r10, sign * bz0)
        col1 = (r01, r11, sign * bz1)
        col2 = (col0[1] * col1[2] - col0[2] * col1[1], col0[2] * col1[0] - col0[0] * col1[2],
                col0[0] * col1[1] - col0[1] * col1[0])
        for i in range(3):
            rots[s, i, 0] = rv[i, 0] * col0[0] + rv[i, 1] * col0[1] + rv[i, 2] * col0[2]
            rots[s, i, 1] = rv[i, 0] * col1[0] + rv[i, 1] * col1[1] + rv[i, 2] * col1[2]
            rots[s, i, 2] = rv[i, 0] * col2[0] + rv[i, 1] * col2[1] + rv[i, 2] * col2[2]
        _square_translation(rots[s], x, y, half, ts[s])
        errs[s] = _square_reprojection_px(rots[s], ts[s], corners, f, cx, cy, half)
    ok = np.isfinite(errs[0]) and np.isfinite(errs[1])
    return ok, rots, ts, errs


@numba.njit(cache=True, inline="always")
def _square_xy(half):
    """The square's corners (TL, TR, BR, BL) in its own plane."""
    return (-half, half, half, -half), (half, half, -half, -half)


@numba.njit(cache=True, inline="always")
def _square_homography(x, y, half):
    """(ok, H with H[2, 2] = 1) taking the square's plane to the normalised points: the unit square's projective
    map onto the quadrilateral (Heckbert 1989) after the square's own affine map onto the unit square."""
    sx = x[0] - x[1] + x[2] - x[3]
    sy = y[0] - y[1] + y[2] - y[3]
    dx1, dx2, dy1, dy2 = x[1] - x[2], x[3] - x[2], y[1] - y[2], y[3] - y[2]
    den = dx1 * dy2 - dx2 * dy1
    h = np.zeros((3, 3))
    if not abs(den) > 1e-300:
        return False, h
    g = (sx * dy2 - dx2 * sy) / den
    k = (dx1 * sy - sx * dy1) / den
    unit = np.array([[x[1] - x[0] + g * x[1], x[3] - x[0] + k * x[3], x[0]],
                     [y[1] - y[0] + g * y[1], y[3] - y[0] + k * y[3], y[0]],
                     [g, k, 1.0]])
    s = 0.5 / half  # (X, Y) -> (u, v) = ((X + h) / 2h, (h - Y) / 2h): TL (0, 0), TR (1, 0), BR (1, 1), BL (0, 1)
    for i in range(3):
        h[i, 0] = unit[i, 0] * s
        h[i, 1] = -unit[i, 1] * s
        h[i, 2] = 0.5 * (unit[i, 0] + unit[i, 1]) + unit[i, 2]
    w = h[2, 2]
    if not abs(w) > 1e-300:
        return False, h
    for i in range(3):
        for j in range(3):
            h[i, j] /= w
    return True, h


@numba.njit(cache=True, inline="always")
def _rotation_onto_ray(v0, v1):
    """A rotation taking the optical axis onto the ray through normalised point (v0, v1): about the axis
    z x (v0, v1, 1), by the angle between them (Rodrigues)."""
    rv = np.eye(3)
    n = math.sqrt(v0 * v0 + v1 * v1)
    if n < 1e-12:
        return rv
    s = math.sqrt(1.0 + n * n)
    cos_t, sin_t = 1.0 / s, n / s
    kx, ky = -v1 / n, v0 / n
    rv[0, 0] = cos_t + (1.0 - cos_t) * kx * kx
    rv[0, 1] = (1.0 - cos_t) * kx * ky
    rv[0, 2] = sin_t * ky
    rv[1, 0] = (1.0 - cos_t) * kx * ky
    rv[1, 1] = cos_t + (1.0 - cos_t) * ky * ky
    rv[1, 2] = -sin_t * kx
    rv[2, 0] = -sin_t * ky
    rv[2, 1] = sin_t * kx
    rv[2, 2] = cos_t
    return rv


@numba.njit(cache=True, inline="always")
def _square_translation(rot, x, y, half, t):
    """t (in place) minimising the algebraic error of (R p + t) against the rays through the normalised
    points: two rows per corner, t0 - x t2 = x (R p)_z - (R p)_x and t1 - y t2 = y (R p)_z - (R p)_y,
    by their 3 x 3 normal equations."""
    xs, ys = _square_xy(half)
    m02 = m12 = m22 = q0 = q1 = q2 = 0.0
    for i in range(4):
        rx = rot[0, 0] * xs[i] + rot[0, 1] * ys[i]
        ry = rot[1, 0] * xs[i] + rot[1, 1] * ys[i]
        rz = rot[2, 0] * xs[i] + rot[2, 1] * ys[i]
        bx, by = x[i] * rz - rx, y[i] * rz - ry
        m02 -= x[i]
        m12 -= y[i]
        m22 += x[i] * x[i] + y[i] * y[i]
        q0 += bx
        q1 += by
        q2 -= x[i] * bx + y[i] * by
    m00 = m11 = 4.0
    det = m00 * (m11 * m22 - m12 * m12) - m02 * m02 * m11
    t[0] = ((m11 * m22 - m12 * m12) * q0 + m02 * m12 * q1 - m02 * m11 * q2) / det
    t[1] = (m02 * m12 * q0 + (m00 * m22 - m02 * m02) * q1 - m00 * m12 * q2) / det
    t[2] = (-m02 * m11 * q0 - m00 * m12 * q1 + m00 * m11 * q2) / det


@numba.njit(cache=True, inline="always")
def _square_reprojection_px(rot, t, corners, f, cx, cy, half):
    """RMS distance per coordinate, in px, between the corners and the square projected by (R, t)."""
    xs, ys = _square_xy(half)
    total = 0.0
    for i in range(4):
        p0 = rot[0, 0] * xs[i] + rot[0, 1] * ys[i] + t[0]
        p1 = rot[1, 0] * xs[i] + rot[1, 1] * ys[i] + t[1]
        p2 = rot[2, 0] * xs[i] + rot[2, 1] * ys[i] + t[2]
        du = f * p0 / p2 + cx - corners[i, 0]
        dv = f * p1 / p2 + cy - corners[i, 1]
        total += du * du + dv * dv
    return math.sqrt(total / 8.0)


@numba.njit(cache=True)
def pose_noise_per_px(obj, rot, t, f):
    """A planar code's pose sensitivity to its corners' pixel noise (``perception.geometry``): the
    reprojection Jacobian J (2 rows per object point) of the pose, perturbed on the right (R exp([d]x), t + dt),
    J^T J's Cholesky factor L, and ||L^-1 g|| for the gradients g of range = hypot(tx, tz), bearing =
    atan2(-tx, tz) and the code's yaw atan2(-R02, R22): the 1-sigma of each per pixel of isotropic noise.
    The quadratic forms g^T (J^T J)^-1 g do not depend on how the rotation is parametrised, so these are
    OpenCV's Rodrigues-vector Jacobian's figures, in one pass with no (8, 6) temporaries. Returns (ok, the
    three sigmas, J^T J, the (3, 6) gradients); ok is False (and the sigmas 0) when J^T J is not positive
    definite: the caller takes a pseudo-inverse."""
    jtj = _reprojection_information(obj, rot, t, f)
    tx, tz = t[0], t[2]
    r2 = max(tx * tx + tz * tz, 1e-12)
    r = math.sqrt(r2)
    f0, f2 = rot[0, 2], rot[2, 2]
    n2 = max(f0 * f0 + f2 * f2, 1e-12)
    grads = np.zeros((3, 6))
    grads[0, 3], grads[0, 5] = tx / r, tz / r
    grads[1, 3], grads[1, 5] = -tz / r2, tx / r2
    # the code's normal (R's third column) under R exp([d]x) moves by d1 R[:, 0] - d0 R[:, 1]
    grads[2, 0] = (f2 * rot[0, 1] - f0 * rot[2, 1]) / n2
    grads[2, 1] = (f0 * rot[2, 0] - f2 * rot[0, 0]) / n2
    ok, sd = _quadratic_forms(jtj, grads)
    return ok, sd, jtj, grads


@numba.njit(cache=True, inline="always")
def _reprojection_information(obj, rot, t, f):
    """J^T J of ``pose_noise_per_px``'s reprojection Jacobian, accumulated a row at a time."""
    jtj = np.zeros((6, 6))
    row = np.empty(6)
    for k in range(obj.shape[0]):
        X0, X1, X2 = obj[k, 0], obj[k, 1], obj[k, 2]
        p0 = rot[0, 0] * X0 + rot[0, 1] * X1 + rot[0, 2] * X2 + t[0]
        p1 = rot[1, 0] * X0 + rot[1, 1] * X1 + rot[1, 2] * X2 + t[1]
        p2 = rot[2, 0] * X0 + rot[2, 1] * X1 + rot[2, 2] * X2 + t[2]
        zi = 1.0 / p2
        for axis in range(2):  # u, then v: d(pixel) / d(camera point) = f / z on the axis, -f p / z^2 on z
            a = f * zi
            c = -f * (p0 if axis == 0 else p1) * zi * zi
            # d(camera point) / d(rotation d_j) = R (e_j x X); d / dt = I
            for j in range(3):
                e0 = 1.0 if j == 0 else 0.0
                e1 = 1.0 if j == 1 else 0.0
                e2 = 1.0 if j == 2 else 0.0
                q0 = e1 * X2 - e2 * X1
                q1 = e2 * X0 - e0 * X2
                q2 = e0 * X1 - e1 * X0
                dr_axis = rot[axis, 0] * q0 + rot[axis, 1] * q1 + rot[axis, 2] * q2
                dr_z = rot[2, 0] * q0 + rot[2, 1] * q1 + rot[2, 2] * q2
                row[j] = a * dr_axis + c * dr_z
            row[3] = a if axis == 0 else 0.0
            row[4] = a if axis == 1 else 0.0
            row[5] = c
            for i in range(6):
                for j in range(6):
                    jtj[i, j] += row[i] * row[j]
    return jtj


@numba.njit(cache=True, inline="always")
def _quadratic_forms(jtj, grads):
    """(ok, sqrt(g^T jtj^-1 g) per row g of grads) by jtj's Cholesky factor L: ||L^-1 g||; ok False (and zeros)
    when jtj is not positive definite."""
    low = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            v = jtj[i, j]
            for m in range(j):
                v -= low[i, m] * low[j, m]
            if i == j:
                if not v > 1e-300:
                    return False, np.zeros(3)
                low[i, i] = math.sqrt(v)
            else:
                low[i, j] = v / low[j, j]
    sd = np.zeros(3)
    y = np.empty(6)
    for g in range(3):
        total = 0.0
        for i in range(6):
            v = grads[g, i]
            for m in range(i):
                v -= low[i, m] * y[m]
            y[i] = v / low[i, i]
            total += y[i] * y[i]
        sd[g] = math.sqrt(total)
    return True, sd


@numba.njit(cache=True)
def drive_back(x, y, t, weight, move, turn, chunks, noise, raster_flat, x0, y0, inv_res, width, height):
    """Poses (x, y, t, in place) driven back through odometry chunks (``motion.survives_history``): chunk c's
    row (rot1, trans, rot2, their 1-sigmas) undone last first (the caller's order), each pose with its own
    distance and turn scale (``move``, ``turn``) and noise[c, i]; weight[i] set to 0 where pose i leaves free
    space (as ``FreeSpace.contains`` looks it up), after any chunk."""
    for c in range(chunks.shape[0]):
        rot1, trans, rot2, sd_rot1, sd_trans, sd_rot2 = (chunks[c, 0], chunks[c, 1], chunks[c, 2], chunks[c, 3],
                                                         chunks[c, 4], chunks[c, 5])
        for i in range(len(x)):
            r1 = rot1 * turn[i] + sd_rot1 * noise[c, i, 0]
            tr = trans * move[i] + sd_trans * noise[c, i, 1]
            r2 = rot2 * turn[i] + sd_rot2 * noise[c, i, 2]
            heading = t[i] - r2
            x[i] -= tr * math.cos(heading)
            y[i] -= tr * math.sin(heading)
            t[i] = heading - r1
            if raster_flat[_cell(x[i], y[i], x0, y0, inv_res, width, height)] == 0:
                weight[i] = 0.0
