"""The perception grid read by the reader before (347b629's candidate search: Otsu's threshold alone) and after
(7063b71: never below EDGE_FLOOR), frame by frame, in one process, alternating which reads first.

    python docs/results/2026-12-24/reader-floor/grid_ab.py PROFILE SEED FRAMES_PER_CELL
"""

import sys
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[4]))

from qrnav_prob.bench import perception as bench  # noqa: E402
from qrnav_prob.perception import decode  # noqa: E402
from qrnav_prob.profiles.camera import load_camera_profile  # noqa: E402


class OtsuAlone(decode.SignReader):
    @staticmethod
    def candidates(grey):
        floor, decode.EDGE_FLOOR = decode.EDGE_FLOOR, 0.0  # no level is below a floor of 0
        try:
            return decode.SignReader.candidates(grey)
        finally:
            decode.EDGE_FLOOR = floor


def main() -> None:
    cv2.setNumThreads(1)
    profile = load_camera_profile(sys.argv[1])
    seed, per = int(sys.argv[2]), int(sys.argv[3])
    readers = {"before": OtsuAlone(), "after": decode.SignReader()}
    read = dict.fromkeys(readers, 0)
    ms: dict[str, list[float]] = {k: [] for k in readers}
    lost = gained = n = 0
    frames = bench._frames(profile, bench.DISTANCES, bench.YAWS_DEG, per, np.random.default_rng(seed))
    for i, (_cond, _d, _yaw, payload, frame, *_) in enumerate(frames):
        ok = {}
        for k in (list(readers) if i % 2 == 0 else list(readers)[::-1]):
            t0 = time.perf_counter()
            ok[k] = any(x.text == payload for x in readers[k].decode(frame))
            ms[k].append((time.perf_counter() - t0) * 1e3)
            read[k] += ok[k]
        lost += ok["before"] and not ok["after"]
        gained += ok["after"] and not ok["before"]
        n += 1
    med = {k: float(np.median(v)) for k, v in ms.items()}
    p95 = {k: float(np.percentile(v, 95)) for k, v in ms.items()}
    print(f"{profile.name} (seed {seed}, {per} per cell): {read['before']} / {read['after']} of {n} read, lost {lost} "
          f"gained {gained}; median {med['before']:.2f} / {med['after']:.2f} ms ({med['before'] / med['after']:.2f}x),"
          f" p95 {p95['before']:.2f} / {p95['after']:.2f} ms")


if __name__ == "__main__":
    main()
