"""CPU per trial of both navigators on DIEM trials 0..N-1 of seed 2, with the qrnav_prob tree at ROOT first on
the path: ``python trial_cpu.py ROOT N``. Run two trees alternately; the ratio is what to read."""

from __future__ import annotations

import dataclasses
import importlib
import sys
import time


def main(root: str, trials: int) -> None:
    sys.path.insert(0, root)
    assert importlib.import_module("qrnav_prob").__file__.startswith(root)
    trial_rows = importlib.import_module("sim.trials").trial_rows
    cell = importlib.import_module("sim.trials").Cell(
        dataclasses.replace(importlib.import_module("sim.scenario").load_scenario("kidnap"), map="diem"))
    trial_rows(cell, 2, 99)  # warm-up: compiled kernels, the map's rasters
    t0 = time.process_time()
    for i in range(trials):
        trial_rows(cell, 2, i)
    print(root, "cpu/trial", round((time.process_time() - t0) / trials, 3))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
