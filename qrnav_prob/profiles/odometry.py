"""Odometry profiles: how far a wheel odometry's pose drifts, systematically and at random.

Real wheel odometry errs mostly systematically: a wheel diameter off by a
fraction gives a scale error in every metre driven, a wheelbase error one in
every turn, and both persist for the whole run (Borenstein and Feng's
UMBmark, 1996, measures exactly these two). A random part adds to them
(slip, uneven floors) and grows with the square root of the distance. Users
of the Create 3 base report ~10 cm of error on a 1 m drive and ~20 cm on 2 m;
plan for 5-10% of distance.

A profile names the 1-sigma error as a fraction of distance (``drift``) and
how it splits: ``systematic_share`` of its variance is a per-run scale error,
the rest a random walk; turns err by ``turn_ratio`` times that fraction of the
angle (the Create 3 fuses its gyro into the heading, which keeps turns better
than distance). The simulator draws its world's odometry from the profile;
the estimators take their motion model from the same profile
(``estimation.motion.motion_config_for``), wider by ``filter_inflation`` so
that they never assume less than the world does unless told to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

from ..config import suggest
from ..defaults import odometry_profile_names
from ..errors import ConfigError
from ..settings import Settings, param, read_settings_file

DEFAULT_DRIFT = 0.05


@dataclass(frozen=True)
class OdometryProfile(Settings):
    name: str = param("drift-5pct", "profile name")
    source: str = param("Create 3 user reports: ~10 cm on 1 m; plan for 5-10% of distance", "where the figure comes "
                                                                                             "from")
    drift: float = param(DEFAULT_DRIFT, "1-sigma position error as a fraction of distance driven", lo=0.0, hi=0.5)
    systematic_share: float = param(0.75, "share of the drift's variance that is a per-run scale error", lo=0.0,
                                    hi=1.0)
    turn_ratio: float = param(0.5, "1-sigma turn error as a fraction of the angle, per unit of drift", lo=0.0,
                              hi=4.0)
    heading_per_m_ratio: float = param(0.2, "1-sigma heading drift per metre [rad/m], per unit of drift", lo=0.0,
                                       hi=4.0)
    filter_inflation: float = param(1.5, "the estimators assume this many times the profile's errors", lo=0.1,
                                    hi=10.0)

    # -- what the simulated world draws -------------------------------------------------------------
    @property
    def scale_sigma(self) -> float:
        """1-sigma per-run scale error of distance."""
        return self.drift * math.sqrt(self.systematic_share)

    @property
    def trans_walk(self) -> float:
        """1-sigma random distance error after 1 m [m / sqrt(m)]."""
        return self.drift * math.sqrt(1.0 - self.systematic_share)

    @property
    def turn_scale_sigma(self) -> float:
        """1-sigma per-run scale error of turns."""
        return self.turn_ratio * self.drift * math.sqrt(self.systematic_share)

    @property
    def turn_walk(self) -> float:
        """1-sigma random turn error after 1 rad [rad / sqrt(rad)]."""
        return self.turn_ratio * self.drift * math.sqrt(1.0 - self.systematic_share)

    @property
    def heading_walk(self) -> float:
        """1-sigma random heading drift after 1 m driven [rad / sqrt(m)]."""
        return self.heading_per_m_ratio * self.drift


def load_odometry_profile(name_path_or_drift: str | float) -> OdometryProfile:
    """A shipped profile by name, a profile YAML by path, or the default profile at another drift fraction."""
    if isinstance(name_path_or_drift, int | float) and not isinstance(name_path_or_drift, bool):
        drift = float(name_path_or_drift)
        if not (math.isfinite(drift) and 0.0 <= drift <= 0.5):
            raise ConfigError("odometry drift", f"{drift!r} is not a fraction of distance in [0, 0.5]")
        for name in odometry_profile_names():  # a shipped level keeps its name and source
            shipped = load_odometry_profile(name)
            if math.isclose(shipped.drift, drift):
                return shipped
        return OdometryProfile(name=f"drift-{drift:g}", source="--odometry-drift", drift=drift)
    text = str(name_path_or_drift)
    names = odometry_profile_names()
    if text in names:
        path = str(resources.files("qrnav_prob.profiles").joinpath("data", "odometry", f"{text}.yaml"))
    elif text.endswith((".yaml", ".yml")):
        path = text
    else:
        raise ConfigError("odometry profile", f"unknown profile '{text}'{suggest(text, names)}; one of "
                                              f"{', '.join(names)}, a YAML file or a drift fraction")
    return read_settings_file(OdometryProfile, path)
