"""Whether the noise a sighting reports covers its errors, per camera profile and distance.

    python tools/corner_noise.py --profile vga --frames 3 --seed 1

A sighting reports the corners' pixel noise (``geometry.CORNER_PX``) propagated through the pose, with the
profile's fitted spreads as floors (``NoiseModel``). This renders the perception bench's frames (the same
sign, distances and yaws, with the profile's degradations), reads them with the real reader, and for each
decoded frame compares the true range, bearing and sign yaw error with the 1-sigma the sighting reports:

- the corner noise that would make the propagated sigma the 68th percentile of the errors (per quantity:
  error / sigma-per-pixel), the figure ``CORNER_PX`` should not be below;
- per distance, the share of errors within the reported sigma (a Gaussian's 0.68) and within 3 sigma (0.997).

Sign yaw errors are taken against the nearer of the two planar solutions (the one read and its reflection
about the line of sight, ``Sighting.flipped_yaw_rad``) when the reading says it is ambiguous (the estimators
weigh both), else against the one it reported; "yaw of either solution" always against the nearer (what is
left once the estimators' flip weight has taken the wrong flips).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from qrnav_prob.angles import wrap  # noqa: E402
from qrnav_prob.bench.perception import DISTANCES, SIGN_SIZE_M, YAWS_DEG, _frames  # noqa: E402
from qrnav_prob.perception.decode import SignReader  # noqa: E402
from qrnav_prob.perception.geometry import NoiseModel, geometry_from_corners, sighting_from_corners  # noqa: E402
from qrnav_prob.profiles.camera import load_camera_profile  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--profile", default="tb4-720p")
    p.add_argument("--frames", type=int, default=3, help="frames per (distance, yaw) cell")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args(argv)
    profile = load_camera_profile(args.profile)
    noise = NoiseModel.for_profile(profile.name)
    reader = SignReader()
    k = profile.intrinsics
    per_px = defaultdict(list)  # quantity -> error / sigma-per-pixel
    covered = defaultdict(lambda: defaultdict(list))  # distance -> quantity -> error / reported sigma
    decoded = total = 0
    for cond, d, _, payload, frame, tr, tb, tyaw, _ in _frames(profile, DISTANCES, YAWS_DEG, args.frames,
                                                              np.random.default_rng(args.seed)):
        if cond != "degraded":
            continue
        total += 1
        det = next((x for x in reader.decode(frame) if x.text == payload), None)
        g = det and geometry_from_corners(det.corners, k, SIGN_SIZE_M)
        if not g:
            continue
        decoded += 1
        z = sighting_from_corners(payload, det.corners, k, SIGN_SIZE_M, noise)
        yaw_err = abs(wrap(g.sign_yaw_rad - tyaw))
        flip_err = abs(wrap(z.flipped_yaw_rad - tyaw))
        if g.yaw_ambiguous:
            yaw_err = min(yaw_err, flip_err)
        either = min(yaw_err, flip_err)
        errors = {"range": (abs(g.range_m - tr), g.range_m_per_px, z.range_sigma_m),
                  "bearing": (abs(wrap(g.bearing_rad - tb)), g.bearing_rad_per_px, z.bearing_sigma_rad),
                  "yaw": (yaw_err, g.sign_yaw_rad_per_px, z.sign_yaw_sigma_rad),
                  "yaw of either solution": (either, g.sign_yaw_rad_per_px, z.sign_yaw_sigma_rad)}
        for q, (err, sd_px, reported) in errors.items():
            per_px[q].append(err / max(sd_px, 1e-12))
            covered[d][q].append(err / reported)
    print(f"corner noise: profile {profile.name} ({profile.width}x{profile.height}), seed {args.seed}, "
          f"{decoded} of {total} degraded frames decoded; reported corner noise {noise.corner_px} px")
    print("  corner px that makes the propagated sigma the errors' 68th percentile: "
          + ", ".join(f"{q} {np.percentile(v, 68.3):.2f}" for q, v in per_px.items())
          + f"; range, bearing and yaw of either solution together (the fit's corner_px) "
            f"{np.percentile(per_px['range'] + per_px['bearing'] + per_px['yaw of either solution'], 68.3):.2f}")
    print("  share of errors within 1 / 3 reported sigma, by distance (a Gaussian: 0.68 / 0.997)")
    for d in sorted(covered):
        print(f"    {d:4.1f} m  n={len(covered[d]['range']):3d}  " + "  ".join(
            f"{q} {np.mean(np.array(v) <= 1):.2f} / {np.mean(np.array(v) <= 3):.2f}" for q, v in covered[d].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
