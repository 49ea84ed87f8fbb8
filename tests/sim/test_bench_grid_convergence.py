import argparse
import json

import pytest

from qrnav_prob.errors import QrnavError
from sim.bench import grid_convergence


def test_the_grid_converges_and_the_pf_stays_within_the_target_on_grid3(capsys):
    """On GRID3 the 0.1 m grid is within 0.01 of a 0.05 m one along the reference test's drive, and the PF
    (2000 particles) within the issue's 0.05 of it."""
    assert grid_convergence.run(argparse.Namespace(map="grid3", cells="0.1,0.05", json=True)) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["sightings"] >= 15 and summary["cells_m"] == [0.1, 0.05]
    assert summary["max_tv"]["grid_0.1"] <= 0.01
    assert summary["max_tv"]["pf"] <= 0.05 and summary["max_tv"]["pf20000"] <= 0.05


def test_one_cell_size_is_refused():
    with pytest.raises(QrnavError, match="--cells"):
        grid_convergence.run(argparse.Namespace(map="grid3", cells="0.1", json=False))
