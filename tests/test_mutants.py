"""tools/mutants.py's list follows the code: a refactor that moves a mutant's text breaks this test, not a later run."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_every_mutant_names_text_that_occurs_once_and_tests_that_exist():
    spec = importlib.util.spec_from_file_location("qrnav_tools_mutants", REPO / "tools" / "mutants.py")
    mutants = sys.modules["qrnav_tools_mutants"] = importlib.util.module_from_spec(spec)  # (its dataclass asks)
    spec.loader.exec_module(mutants)
    assert len(mutants.MUTANTS) >= 40 and len({m.name for m in mutants.MUTANTS}) == len(mutants.MUTANTS)
    for m in mutants.MUTANTS:
        assert mutants.check(m) is None, f"mutant {m.name}: {mutants.check(m)}"  # the tool's own refusal
        assert m.new != m.old and all((REPO / t.split("::")[0]).exists() for t in m.tests), m.name
