"""Provenance: the installation's digest follows its package versions; the commit is the checkout's."""

from __future__ import annotations

import re
from pathlib import Path

from sim import provenance

REPO = Path(__file__).resolve().parents[2]


def test_the_digest_changes_with_a_package_version(monkeypatch):
    digest = provenance.environment_digest()
    assert re.fullmatch(r"[0-9a-f]{8}", digest)
    versions = dict(provenance.package_versions(), numpy="0.0.1")
    monkeypatch.setattr(provenance, "package_versions", lambda: versions)
    provenance.environment_digest.cache_clear()
    try:
        assert provenance.environment_digest() != digest
    finally:
        provenance.environment_digest.cache_clear()


def test_the_commit_is_the_checkouts():
    commit = provenance.code_commit()
    if (REPO / ".git").exists():
        assert commit is not None and re.fullmatch(r"[0-9a-f]{4,40}(\+dirty)?", commit), commit
    else:  # an unpacked sdist: no commit to name
        assert commit is None


def test_rows_without_an_installation_count_as_unknown():
    assert provenance.mixed_environments([{"environment": "b"}, {}, {"environment": "a"}]) == ["a", "b", "unknown"]
