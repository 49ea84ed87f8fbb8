"""Defaults and names the command line needs before anything heavy is imported (no numpy, no OpenCV)."""

from __future__ import annotations

from importlib import resources

ESTIMATOR_NAMES = ("pf", "fg", "exact")
# what the navigator runs on unless told otherwise: the particle filter (docs/estimators.md: more successes and
# fewer wrong transitions than the factor graph on the same kidnap trials, at 0.6x the CPU)
DEFAULT_ESTIMATOR = "pf"
DEFAULT_CAMERA_PROFILE = "tb4-720p"  # the stream to run on the robot (README: camera profiles)
DEFAULT_ODOMETRY_PROFILE = "drift-5pct"


def _names(kind: str, suffix: str = ".yaml") -> list[str]:
    folder = resources.files("qrnav_prob.profiles").joinpath("data", kind)
    return sorted(p.name.removesuffix(suffix) for p in folder.iterdir() if p.name.endswith(suffix))


def camera_profile_names() -> list[str]:
    """The camera profiles shipped with the package."""
    return _names("camera")


def odometry_profile_names() -> list[str]:
    return _names("odometry")
