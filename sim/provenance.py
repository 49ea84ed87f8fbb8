"""What a trial's rows depend on besides (seed, cell, trial index): the numeric packages, and the code.

A trial branches on floating-point comparisons (a particle inside a gate, a belief over the threshold), so an
installation whose numpy rounds one float32 sine differently changes some trials' rows, and a trial that branches
differently once goes its own way from there. Each row carries the digest of the installation that computed it
(``environment``: on a cluster, the worker's own), and a run's summary says which versions and which commit that
is, so a table that mixes installations says so instead of hiding it.
"""

from __future__ import annotations

import functools
import hashlib
import json
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from qrnav_prob import __version__

# the packages whose arithmetic reaches a trial's rows (the reader's only in the rendered camera)
NUMERIC_PACKAGES = ("numpy", "scipy", "numba", "llvmlite", "gtsam", "opencv-python-headless", "zxing-cpp",
                    "filterpy")
SOURCE = Path(__file__).resolve().parents[1]


@functools.cache
def package_versions() -> dict[str, str | None]:
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in NUMERIC_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


@functools.cache
def environment_digest() -> str:
    """Eight hex digits of the package versions (not of the commit: a commit that changes no arithmetic would
    otherwise split a resumed table in two)."""
    return hashlib.sha256(json.dumps(package_versions(), sort_keys=True).encode()).hexdigest()[:8]


def code_commit() -> str | None:
    """The source's git commit, "+dirty" when its code differs from it; None outside a git checkout."""
    try:
        head = subprocess.run(["git", "-C", str(SOURCE), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(SOURCE), "status", "--porcelain", "--", "qrnav_prob", "sim"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


def environment() -> dict:
    """The record a summary carries: digest, versions, commit."""
    return {"digest": environment_digest(), "packages": package_versions(), "commit": code_commit(),
            "qrnav_prob": __version__}


def mixed_environments(rows: list[dict]) -> list[str]:
    """The distinct installations of some rows (rows from before rows carried one count as "unknown")."""
    return sorted({str(r.get("environment", "unknown")) for r in rows})
