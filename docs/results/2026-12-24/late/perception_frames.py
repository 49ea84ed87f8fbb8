"""The perception bench's frames (seed 1, PROFILE, FRAMES per cell) read by the reader with one of its crop passes
as it was and as it is now: decodes per condition, CPU per frame.

    python docs/results/2026-12-24/late/perception_frames.py binarise tb4-720p 3
    python docs/results/2026-12-24/late/perception_frames.py sharpen tb4-720p 3

``binarise``: OpenCV's full-resolution Gaussian adaptive threshold against the local mean at a quarter of the
resolution (691b3a7; its recorded output ran at 691b3a7, whose crops were sharpened with the Gaussian mask).
``sharpen``: the crops' unsharp mask with a Gaussian blur against OpenCV's stack blur (eae7477).
"""

import collections
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[4]))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from qrnav_prob.bench import perception as bench  # noqa: E402
from qrnav_prob.perception import decode  # noqa: E402
from qrnav_prob.profiles.camera import load_camera_profile  # noqa: E402


def full_resolution_threshold(img):
    block = max(15, (min(img.shape) // 8) | 1)
    return cv2.adaptiveThreshold(img, 255, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, cv2.THRESH_BINARY, block, 5)


def gaussian_mask(big, up):
    return cv2.addWeighted(big, 1.8, cv2.GaussianBlur(big, (0, 0), up * 0.6), -0.8, 0)


PASSES = {"binarise": ("_binarise", full_resolution_threshold, decode._binarise),
          "sharpen": ("_sharpen", gaussian_mask, decode._sharpen)}


def main(which: str, profile_name: str, per_cell: int) -> None:
    name_in_module, before, now = PASSES[which]
    cv2.setNumThreads(1)
    profile = load_camera_profile(profile_name)
    rng = np.random.default_rng(1)
    reader = decode.SignReader()
    tally, cpu, n = collections.Counter(), collections.Counter(), 0
    for cond, d, yaw, payload, frame, *_ in bench._frames(profile, bench.DISTANCES, bench.YAWS_DEG, per_cell, rng):
        n += 1
        read = {}
        for name, version in (("old", before), ("new", now)):
            setattr(decode, name_in_module, version)
            c0 = time.process_time()
            found = reader.decode(frame)
            cpu[name] += time.process_time() - c0
            read[name] = any(x.text == payload for x in found)
            tally[name, cond] += read[name]
            tally[name, "wrong"] += any(x.text != payload for x in found)
        if read["old"] != read["new"]:
            tally["diff", cond, d, yaw, read["new"]] += 1
    print(profile.name, "frames", n, {k: v for k, v in tally.items() if k[0] in ("old", "new")})
    print(f"  ms/frame old {cpu['old'] / n * 1e3:.2f} new {cpu['new'] / n * 1e3:.2f}")
    print("  differing cells:", {k[1:]: v for k, v in tally.items() if k[0] == "diff"})


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
