"""The robot's configuration tree: the estimators' camera model comes from the profile, gates wide, evidence narrow."""

from __future__ import annotations

import json
import math

import pytest

from qrnav_prob.errors import ConfigError
from qrnav_prob.perception.render import code_modules
from qrnav_prob.profiles.camera import load_camera_profile
from qrnav_prob.profiles.detection import DetectionModel
from qrnav_prob.profiles.odometry import load_odometry_profile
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


def test_the_policys_view_is_the_confident_one_by_default_and_reaches_farther_at_a_lower_frame_share(corridor):
    """The evidence policy predicts readings where the profile's reader decodes view_frame_p of single frames:
    0.9 is the estimators' confident view (the same object); a lower share reaches farther, within the gates,
    and the stack's policy plans with it while the estimator keeps its own."""
    import numpy as np

    from qrnav_prob.navigation.navigator import Navigator
    from qrnav_prob.robot.stack import RobotStack

    base = RobotConfig()
    default = base.navigator_config().evidence
    assert (default.view_range_m, default.view_min_range_m) == (base.estimator_config().unseen.range_m,
                                                                base.estimator_config().unseen.min_range_m)
    wide_cfg = override(base, {"navigator.evidence.view_frame_p": 0.5})
    wide = wide_cfg.navigator_config().evidence
    assert base.estimator_config().unseen.range_m < wide.view_range_m < base.estimator_config().sighting.max_range_m
    for cfg, same in ((base, True), (wide_cfg, False)):
        est = cfg.make_estimator(corridor, np.random.default_rng(0))
        stack = RobotStack(corridor, est, Navigator(corridor, cfg.navigator_config()))
        view = stack.navigator._policy.view
        assert (view is est.unseen) == same
        assert view.cfg.range_m == cfg.navigator_config().evidence.view_range_m
    assert est.unseen.cfg.range_m == base.estimator_config().unseen.range_m  # the estimator's view is its own


def test_profile_and_model_files_are_parsed_once_per_content_and_an_edit_is_read_anew(tmp_path):
    """Every trial loads the same files: the second load of unchanged text is the first's record, while an edit
    (or a breakage) of the file is seen at the next load."""
    assert load_camera_profile("tb4-preview") is load_camera_profile("tb4-preview")
    assert load_odometry_profile("drift-5pct") is load_odometry_profile("drift-5pct")
    profile = tmp_path / "cam.yaml"
    profile.write_text("name: mine\nprocess_hz: 10.0\n")
    assert load_camera_profile(str(profile)).process_hz == 10.0
    profile.write_text("name: mine\nprocess_hz: 5.0\n")
    assert load_camera_profile(str(profile)).process_hz == 5.0
    profile.write_text("name: mine\nprocess_hz: 50.0\n")  # more than the 30 frames/s the camera publishes
    with pytest.raises(ConfigError, match="process_hz"):
        load_camera_profile(str(profile))
    model = tmp_path / "model.json"
    fitted = json.loads(open(DetectionModel.load("vga").source).read())
    model.write_text(json.dumps(fitted))
    assert DetectionModel.load(str(model)) is DetectionModel.load(str(model))
    fitted["fit"]["range_fraction"] = 0.5
    model.write_text(json.dumps(fitted))
    assert DetectionModel.load(str(model)).range_fraction == 0.5
    model.write_text("{")
    with pytest.raises(ConfigError, match="model.json"):
        DetectionModel.load(str(model))
