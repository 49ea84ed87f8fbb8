"""tools/trial_cpu.py: one half of a paired CPU comparison, with a digest that says whether the rows agree."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "trial_cpu.py"


def _tool():
    spec = importlib.util.spec_from_file_location("trial_cpu", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_it_times_trials_and_digests_their_rows_the_same_each_run(capsys):
    tool = _tool()
    for _ in range(2):
        assert tool.main(["--first", "1", "--last", "2", "--map", "grid3"]) == 0
    first, second = (json.loads(line) for line in capsys.readouterr().out.splitlines())
    assert first["rows"] == 2 and first["cpu_s"] > 0 and len(first["rows_digest"]) == 16
    assert first["rows_digest"] == second["rows_digest"] and first["tree"] == str(TOOL.parents[1])


def test_a_tree_that_is_not_a_checkout_is_refused_in_one_line(tmp_path, capsys):
    with pytest.raises(SystemExit):
        _tool().main(["--tree", str(tmp_path)])
    assert f"--tree {tmp_path}: not a qrnav_prob checkout" in capsys.readouterr().err
