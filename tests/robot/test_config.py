"""The robot's configuration tree: the estimators' camera model comes from the profile, gates wide, evidence narrow."""

from __future__ import annotations

import math

import pytest

from qrnav_prob.perception.render import code_modules
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.profiles.detection import DetectionModel
from qrnav_prob.robot.config import RobotConfig, sighting_config_for, unseen_config_for
from qrnav_prob.settings import override

PROFILES = ["tb4-720p", "tb4-preview", "vga"]


@pytest.mark.parametrize("profile", PROFILES)
def test_the_sighting_gates_hold_every_reading_the_reader_can_make(profile):
    """A reading outside a gate is fatal to its true pose: the gates reach past the last range the measured reader
    ever decodes, and hold the whole frame."""
    cam = load_camera_profile(profile)
    m = DetectionModel.load(profile)
    cfg = sighting_config_for(cam, 0.2)
    modules = code_modules("STRAIGHTON")
    assert m.probability(m.px_per_module(cfg.max_range_m, 0.2, modules), 0.0) < 1e-3
    assert cfg.max_range_m >= m.range_for(1e-3, 0.2, modules)
    assert cfg.half_fov_deg == pytest.approx(cam.hfov_deg / 2)
    assert m.probability(m.px_per_module(1.5, 0.2, modules), math.radians(cfg.readable_angle_deg)) < 1e-3
    assert cfg.sign_yaw_flip_probability >= m.wrong_flip_share


@pytest.mark.parametrize("profile", PROFILES)
def test_the_confident_view_lies_inside_the_gates(profile):
    cam = load_camera_profile(profile)
    gates, view = sighting_config_for(cam, 0.2), unseen_config_for(cam, 0.2)
    assert view.range_m < gates.max_range_m and view.incidence_deg < gates.readable_angle_deg


def test_the_profiles_reach_the_estimators_unless_told_not_to():
    cfg = override(RobotConfig(), {"camera.profile": "tb4-preview"})
    assert cfg.estimator_config().sighting.max_range_m < 3.0
    assert cfg.estimator_config().unseen.range_m < 1.5
    off = override(cfg, {"estimator.from_profiles": False})
    assert off.estimator_config() == off.estimator.common
