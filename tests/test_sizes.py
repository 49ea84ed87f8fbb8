"""Sizes a reader can hold in mind: no source file over 400 lines, no class over 300, no function over 60, unless a
one-line ``# size: reason`` comment stands at its head (directly above it or its decorators)."""

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LIMITS = {"file": 400, "class": 300, "function": 60}


def _sources():
    return sorted((REPO / "qrnav_prob").rglob("*.py")) + sorted((REPO / "sim").rglob("*.py"))


def _reasoned(lines: list[str], node) -> bool:
    head = min([node.lineno, *(d.lineno for d in getattr(node, "decorator_list", []))])
    above = lines[head - 2].strip() if head >= 2 else ""
    return above.startswith("# size:") and len(above) > len("# size: ") + 10


def oversized(path: Path) -> list[str]:
    """What in one file is over its limit without a reason."""
    text = path.read_text()
    lines = text.splitlines()
    where = path.relative_to(REPO) if path.is_relative_to(REPO) else path
    found = []
    if len(lines) > LIMITS["file"] and not (lines and lines[0].startswith("# size:")):
        found.append(f"{where}: {len(lines)} lines (at most {LIMITS['file']})")
    for node in ast.walk(ast.parse(text)):
        kind = ("class" if isinstance(node, ast.ClassDef) else
                "function" if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) else None)
        if kind is None:
            continue
        n = node.end_lineno - node.lineno + 1
        if n > LIMITS[kind] and not _reasoned(lines, node):
            found.append(f"{where}:{node.lineno}: {kind} {node.name} is {n} lines (at most {LIMITS[kind]})")
    return found


def test_no_file_class_or_function_is_over_its_size_without_a_reason():
    problems = [p for path in _sources() for p in oversized(path)]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("source, reason, expected", [
    ("def f():\n" + "    x = 1\n" * 61, "", ["function f is 62 lines"]),
    ("def f():\n" + "    x = 1\n" * 61, "# size: one table of flags read top to bottom\n", []),
    ("def f():\n" + "    x = 1\n" * 59, "", []),
    ("class C:\n" + "    x = 1\n" * 300, "", ["class C is 301 lines"]),
    ("class C:\n" + "    x = 1\n" * 300, "# size:\n", ["class C is 301 lines"]),  # a reason must say something
])
def test_the_size_check_finds_what_is_over_and_honours_a_reason(tmp_path, source, reason, expected):
    path = tmp_path / "m.py"
    path.write_text(reason + source)
    found = oversized(path)
    assert len(found) == len(expected) and all(e in f for e, f in zip(expected, found, strict=True)), found
