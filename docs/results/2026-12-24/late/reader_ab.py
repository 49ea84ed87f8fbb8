"""The reader of two trees on the same recorded mission stream, alternated: CPU per frame and frames read.

    python reader_ab.py STREAM_DIR OLD_ROOT NEW_ROOT [ROUNDS]

STREAM_DIR: a folder of frame*.png; an empty or missing one is first filled with ``qrnav bench robot``'s mission
(DIEM, tb4-720p, seed 1, 120 s; recorded with NEW_ROOT's code). Each round reads every frame in a fresh process
per tree (OpenCV on one thread, as the camera node runs it); the figures to read are the ratios.
"""

import json
import pathlib
import subprocess
import sys

import numpy as np

ONE_TREE = r'''
import glob, json, sys, time
sys.path.insert(0, sys.argv[1])
import cv2, numpy as np
import qrnav_prob
assert qrnav_prob.__file__.startswith(sys.argv[1])
from qrnav_prob.perception.decode import SignReader
cv2.setNumThreads(1)
frames = [cv2.imread(f) for f in sorted(glob.glob(sys.argv[2] + "/frame*.png"))]
reader = SignReader()
for frame in frames[:20]:
    reader.decode(frame)
ms, texts = [], []
for frame in frames:
    c0 = time.process_time()
    found = reader.decode(frame)
    ms.append((time.process_time() - c0) * 1e3)
    texts.append(sorted(d.text for d in found))
print(json.dumps({"ms": ms, "texts": texts}))
'''


def record(folder: pathlib.Path, root: str) -> None:
    code = ("import sys, pathlib; sys.path.insert(0, sys.argv[1]);"
            "from sim.bench.robot import record_mission; from qrnav_prob.mapfile import load_map;"
            "from qrnav_prob.profiles.camera import load_camera_profile; from qrnav_prob.robot.config import "
            "RobotConfig; from qrnav_prob.settings import override;"
            "cfg = override(RobotConfig(), {'camera.profile': 'tb4-720p'});"
            "print(record_mission(load_map('diem'), load_camera_profile('tb4-720p'), cfg, 120.0, 1, "
            "pathlib.Path(sys.argv[2])))")
    folder.mkdir(parents=True, exist_ok=True)
    subprocess.run([sys.executable, "-c", code, root, str(folder)], check=True, cwd=root)


def main(stream: str, old: str, new: str, rounds: int) -> None:
    folder = pathlib.Path(stream)
    if not list(folder.glob("frame*.png")):
        record(folder, new)
    runs: dict[str, list[dict]] = {old: [], new: []}
    for _ in range(rounds):
        for root in (old, new):
            done = subprocess.run([sys.executable, "-c", ONE_TREE, root, stream], capture_output=True, text=True,
                                  check=True)
            runs[root].append(json.loads(done.stdout.strip().splitlines()[-1]))
    for root, rs in runs.items():
        medians = [float(np.median(r["ms"])) for r in rs]
        p95s = [float(np.percentile(r["ms"], 95)) for r in rs]
        read = sum(bool(t) for t in rs[0]["texts"])
        print(f"{root}: {read} of {len(rs[0]['texts'])} frames read; median per round "
              f"{' '.join(f'{m:.2f}' for m in medians)} ms, p95 {' '.join(f'{p:.2f}' for p in p95s)} ms")
    a, b = runs[old][0]["texts"], runs[new][0]["texts"]
    print("frames read by the old tree only:", [i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x and not y])
    print("... by the new only:", [i for i, (x, y) in enumerate(zip(a, b, strict=True)) if y and not x])
    mo = np.median([np.median(r["ms"]) for r in runs[old]])
    mn = np.median([np.median(r["ms"]) for r in runs[new]])
    po = np.median([np.percentile(r["ms"], 95) for r in runs[old]])
    pn = np.median([np.percentile(r["ms"], 95) for r in runs[new]])
    print(f"new / old, medians of the rounds: median {mn / mo:.2f}x, p95 {pn / po:.2f}x")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]) if len(sys.argv) > 4 else 3)
