r"""Old and new trials alternating in one process on one core: the trials' CPU ratio, old / new, on this noisy machine.

The old tree (caaf4e5) is imported under other names beside this checkout's packages:

    git archive caaf4e5 --prefix=old/ | tar -x -C /tmp
    mkdir /tmp/oldpkg && cp -r /tmp/old/qrnav_prob /tmp/oldpkg/qrnav_old && cp -r /tmp/old/sim /tmp/oldpkg/sim_old
    cp -r /tmp/old/maps /tmp/oldpkg/qrnav_old/maps
    cd /tmp/oldpkg && grep -rl "qrnav_prob\|sim" --include=*.py . | xargs sed -i 's/qrnav_prob/qrnav_old/g;
        s/from sim\b/from sim_old/g; s/import sim\b/import sim_old/g; s/from sim\./from sim_old./g'
    sed -i 's/resources.files("sim")/resources.files("sim_old")/' sim_old/scenario.py
    taskset -c 0 python ab_in_process.py 1 31   # DIEM trials 1-30, seed 2, both navigators; which first alternates
"""

import dataclasses
import sys
import time

sys.path.insert(0, "/tmp/oldpkg")

import sim_old.scenario as old_scenario  # noqa: E402
import sim_old.trials as old_trials  # noqa: E402

import sim.scenario as new_scenario  # noqa: E402
import sim.trials as new_trials  # noqa: E402


def cell(trials, scenario):
    return trials.Cell(dataclasses.replace(scenario.load_scenario("kidnap"), map="diem"), ("pf",), ("active",),
                       baseline=True)


def main() -> None:
    runs = [(old_trials, cell(old_trials, old_scenario)), (new_trials, cell(new_trials, new_scenario))]
    for trials, c in runs:
        trials.trial_rows(c, 2, 0)  # (imports, rasters, compiled kernels' caches)
    cpu = [0.0, 0.0]
    first, last = int(sys.argv[1]), int(sys.argv[2])
    for i in range(first, last):
        for which in (0, 1) if i % 2 else (1, 0):
            trials, c = runs[which]
            c0 = time.process_time()
            trials.trial_rows(c, 2, i)
            cpu[which] += time.process_time() - c0
    print(f"old {cpu[0]:.2f} s new {cpu[1]:.2f} s ratio old/new {cpu[0] / cpu[1]:.3f}")


if __name__ == "__main__":
    main()
