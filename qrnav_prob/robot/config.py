"""The robot's configuration tree: one typed source for the ROS parameters, the params YAML and the simulator.

``RobotConfig`` holds the camera (profile, sign size, decode rate, debounce),
the odometry profile, the estimator (which one, and each one's settings), the
navigator and the executor. The ROS nodes declare one parameter per leaf
(dotted names: ``estimator.pf.n_particles``); ``qrnav ros params`` prints the
params YAML generated from the defaults (the shipped file is tested equal to
it); scenario files of the simulator override leaves the same way.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from ..defaults import DEFAULT_CAMERA_PROFILE, DEFAULT_ODOMETRY_PROFILE
from ..errors import ConfigError
from ..estimation import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES, EstimatorConfig, make_estimator
from ..estimation.fg_config import FactorGraphConfig
from ..estimation.grid_filter import GridFilterConfig
from ..estimation.likelihood import SightingModelConfig
from ..estimation.motion import motion_config_for
from ..estimation.particle_filter import ParticleFilterConfig
from ..estimation.unseen import UnseenConfig
from ..navigation.decisions import NavigatorConfig
from ..navigation.executor import ExecutorConfig
from ..perception.debounce import DebounceConfig
from ..perception.render import code_modules
from ..profiles.camera import CameraProfile, load_camera_profile
from ..profiles.detection import DetectionModel
from ..profiles.odometry import load_odometry_profile
from ..settings import Settings, param, section

SIGN_SIZE_M = 0.20
VIEW_EDGE_MARGIN_DEG = 0.0  # the estimators' field of view: the frame's (a sign read in it has its centre inside)
READABLE_RANGE_P = 0.001  # the estimators' range gate: where the reader still decodes 1 frame in 1000 head-on ...
RANGE_MARGIN = 1.05  # ... and this much farther (the reading's own range noise): a reading past a gate is fatal
FLIP_MARGIN = 1.5  # the estimators' flip probability: the measured wrong-flip share times this ...
MIN_FLIP_PROBABILITY = 0.01  # ... and never less
CONFIDENT_P = 0.9  # negative information: where the reader decodes 9 frames in 10 head-on ...
CONFIDENT_SHARE = 0.8  # ... and only this share of that range (and 1 / this of its nearest end)


@dataclass(frozen=True)
class EstimatorSettings(Settings):
    kind: str = param(DEFAULT_ESTIMATOR, "pf (particle filter), fg (factor graph, gtsam) or exact (grid, slow)",
                      choices=ESTIMATOR_NAMES)
    seed: int = param(0, "random seed: the same inputs give the same belief", lo=0, hi=2**31 - 1)
    from_profiles: bool = param(True, "motion noise from the odometry profile, view gates from the camera profile "
                                      "(false: common.motion and common.sighting as given)")
    common: EstimatorConfig = section(EstimatorConfig, "what every estimator shares")
    pf: ParticleFilterConfig = section(ParticleFilterConfig, "the particle filter")
    fg: FactorGraphConfig = section(FactorGraphConfig, "the factor graph")
    exact: GridFilterConfig = section(GridFilterConfig, "the exact grid filter")


@dataclass(frozen=True)
class CameraConfig(Settings):
    profile: str = param(DEFAULT_CAMERA_PROFILE, "camera profile: a shipped name (tb4-720p, tb4-preview, vga) or "
                                                 "a YAML file")
    sign_size_m: float = param(SIGN_SIZE_M, "printed side of the codes", unit="m", lo=0.02, hi=2.0, live=True)
    process_hz: float = param(0.0, "frames decoded per second, the rest dropped (0: the profile's)", unit="Hz",
                              lo=0.0, hi=240.0, live=True)
    max_pixels: int = param(4096 * 4096, "frames larger than this are refused before decoding", lo=1024,
                            hi=2**28)
    # on frames this small OpenCV's idle pool threads spin: two threads took 1.6x the CPU of one (docs/robot-budget)
    reader_threads: int = param(1, "OpenCV threads of the reader (0: one per core); one costs the least CPU",
                                lo=0, hi=64)
    debounce: DebounceConfig = section(DebounceConfig, "what `command` publishes: consensus and repeats")


@dataclass(frozen=True)
class RobotConfig(Settings):
    camera: CameraConfig = section(CameraConfig, "the camera and its reader")
    odometry_profile: str = param(DEFAULT_ODOMETRY_PROFILE, "odometry drift the estimators plan for: a shipped "
                                                            "name (drift-2pct, drift-5pct, drift-10pct) or a file")
    estimator: EstimatorSettings = section(EstimatorSettings, "the localiser")
    navigator: NavigatorConfig = section(NavigatorConfig, "the mission navigator")
    executor: ExecutorConfig = section(ExecutorConfig, "turning actions into motion")

    def camera_profile(self) -> CameraProfile:
        return load_camera_profile(self.camera.profile)

    def estimator_config(self) -> EstimatorConfig:
        """The estimators' shared config, with the profiles applied (unless ``estimator.from_profiles`` is off)."""
        common = self.estimator.common
        if not self.estimator.from_profiles:
            return common
        motion = motion_config_for(load_odometry_profile(self.odometry_profile), common.motion)
        profile = self.camera_profile()
        sighting = sighting_config_for(profile, self.camera.sign_size_m, common.sighting)
        unseen = unseen_config_for(profile, self.camera.sign_size_m, common.unseen)
        return dataclasses.replace(common, motion=motion, sighting=sighting, unseen=unseen)

    def navigator_config(self) -> NavigatorConfig:
        """The navigator's config, its legs ending within the estimators' confident range of their sign
        (``read_distance_m`` 0): the far end of the negative information's view, from the camera profile; the
        evidence policy's view (``evidence.view_range_m`` 0) where the profile's reader decodes a sign in
        ``evidence.view_frame_p`` of the frames."""
        nav = self.navigator
        if nav.read_distance_m <= 0:
            nav = dataclasses.replace(nav, read_distance_m=self.estimator_config().unseen.range_m)
        evidence = nav.evidence
        if evidence.view_range_m <= 0 and self.estimator.from_profiles:
            view = unseen_config_for(self.camera_profile(), self.camera.sign_size_m, self.estimator.common.unseen,
                                     evidence.view_frame_p)
            evidence = dataclasses.replace(evidence, view_range_m=view.range_m, view_min_range_m=view.min_range_m)
            nav = dataclasses.replace(nav, evidence=evidence)
        return nav

    def make_estimator(self, model, rng):
        kind = self.estimator.kind
        return make_estimator(kind, model, rng, self.estimator_config(), getattr(self.estimator, kind))


def sighting_config_for(profile: CameraProfile, sign_size_m: float,
                        base: SightingModelConfig | None = None) -> SightingModelConfig:
    """The estimators' view gates for a camera profile: its field of view, and the range its reader reaches.

    The gates must hold everything the reader can read (a reading a gate
    refuses leaves its true pose the misread floor): the range is where the
    profile's fitted detection model still decodes a sign head-on in one frame
    of a thousand, RANGE_MARGIN on; the field of view is the frame's; a decided
    sign yaw is
    the wrong planar solution as often as the fit measured (with a margin).
    Only these come from the profile: the estimators keep their own (0/1)
    model of the view.
    """
    base = base or SightingModelConfig()
    half_fov = profile.hfov_deg / 2 - VIEW_EDGE_MARGIN_DEG
    flip = base.sign_yaw_flip_probability
    try:
        detection = DetectionModel.load(profile.name)
        reach = RANGE_MARGIN * detection.range_for(READABLE_RANGE_P, sign_size_m, code_modules("STRAIGHTON"))
        flip = round(min(max(FLIP_MARGIN * detection.wrong_flip_share, MIN_FLIP_PROBABILITY), 0.5), 3)
    except ConfigError:  # a profile without a fitted model keeps the base range
        reach = base.max_range_m
    reach = min(max(reach, 0.5), 20.0) if math.isfinite(reach) else base.max_range_m
    return dataclasses.replace(base, half_fov_deg=half_fov, max_range_m=round(reach, 2),
                               sign_yaw_flip_probability=flip)


def unseen_config_for(profile: CameraProfile, sign_size_m: float, base: UnseenConfig | None = None,
                      frame_p: float = CONFIDENT_P) -> UnseenConfig:
    """The confident view of negative information for a camera profile, from its fitted detection model.

    Where the reader decodes a sign at the view's largest incidence in
    ``frame_p`` (CONFIDENT_P) of the frames, kept CONFIDENT_SHARE inside both ends; the
    blur reach is the smallest
    (farthest such range x turn rate) over the turn rates measured, by the
    same share. A profile without a fitted model keeps the base values.
    """
    base = base or UnseenConfig()
    try:
        detection = DetectionModel.load(profile.name)
    except ConfigError:
        return base
    modules = code_modules("STRAIGHTON")
    incidence = math.radians(base.incidence_deg)
    near, far = detection.readable_span(frame_p, sign_size_m, modules, 0.0, incidence)
    if far <= near:
        return dataclasses.replace(base, enabled=False)
    blur = [detection.readable_span(frame_p, sign_size_m, modules, w, incidence)[1] * w
            for w in detection.turn_rates()]
    blur_reach = min([b for b in blur if b > 0], default=base.blur_reach_m_rad_s / CONFIDENT_SHARE)
    return dataclasses.replace(base, range_m=round(CONFIDENT_SHARE * far, 2),
                               min_range_m=round(near / CONFIDENT_SHARE, 2),
                               blur_reach_m_rad_s=round(CONFIDENT_SHARE * blur_reach, 3))
