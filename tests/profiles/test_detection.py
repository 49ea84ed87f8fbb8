"""The detection models shipped per camera profile, and the compiled rate-table look-up."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from qrnav_prob.errors import ConfigError
from qrnav_prob.perception.render import code_modules
from qrnav_prob.profiles.detection import DetectionModel

PROFILES = ["tb4-720p", "tb4-preview", "vga"]


def reference_rates(table, ppm, inc, sp):
    """RateTable's interpolation as numpy computed it before the kernel."""
    def bilinear(grid, xs, ys, x, y):
        i = np.clip(np.searchsorted(xs, x, side="right") - 1, 0, len(xs) - 2)
        j = np.clip(np.searchsorted(ys, y, side="right") - 1, 0, len(ys) - 2)
        tx = (x - xs[i]) / (xs[i + 1] - xs[i])
        ty = (y - ys[j]) / (ys[j + 1] - ys[j])
        return ((1 - tx) * (1 - ty) * grid[i, j] + tx * (1 - ty) * grid[i + 1, j]
                + (1 - tx) * ty * grid[i, j + 1] + tx * ty * grid[i + 1, j + 1])

    lp = np.clip(np.log(np.maximum(ppm, 1e-3)), table.log_ppm[0], table.log_ppm[-1])
    inc = np.clip(np.abs(inc), table.incidence[0], table.incidence[-1])
    sp = np.clip(np.abs(sp), table.speed[0], table.speed[-1])
    by_speed = np.stack([bilinear(table.rate[k], table.log_ppm, table.incidence, lp, inc)
                         for k in range(len(table.speed))])
    if len(table.speed) == 1:
        return by_speed[0]
    j = np.clip(np.searchsorted(table.speed, sp, side="right") - 1, 0, len(table.speed) - 2)
    t = (sp - table.speed[j]) / (table.speed[j + 1] - table.speed[j])
    n = np.arange(by_speed.shape[1])
    return (1 - t) * by_speed[j, n] + t * by_speed[j + 1, n]


@pytest.mark.parametrize("profile", PROFILES)
def test_the_compiled_table_is_the_numpy_interpolation(profile):
    m = DetectionModel.load(profile)
    rng = np.random.default_rng(3)
    ppm = np.exp(rng.uniform(-1.0, 5.0, 2000))  # off the grid at both ends too
    inc = rng.uniform(-1.6, 1.6, 2000)
    sp = rng.uniform(-2.0, 2.0, 2000)
    assert np.allclose(m.table(ppm, inc, sp), reference_rates(m.table, ppm, inc, sp), rtol=0, atol=1e-12)
    assert m.table(np.array(3.0), 0.1, 0.0).shape == ()


@pytest.mark.parametrize("profile", PROFILES)
def test_each_profile_decodes_near_signs_head_on_and_none_far_away(profile):
    m = DetectionModel.load(profile)
    modules = code_modules("STRAIGHTON")
    near, far = m.readable_span(0.9, 0.2, modules)
    assert m.nearest_m <= near < far < 10.0
    assert m.probability(m.px_per_module(far * 1.5, 0.2, modules), 0.0) < 0.5
    assert m.probability(m.px_per_module(near, 0.2, modules), 0.0, 2.0) < m.probability(
        m.px_per_module(near, 0.2, modules), 0.0, 0.0) + 1e-9  # turning never helps
    assert m.provenance.get("command")  # where it came from


def test_a_broken_model_file_is_one_line_naming_it(tmp_path):
    bad = tmp_path / "model.json"
    bad.write_text(json.dumps({"fit": {"a": 1.0}}))
    with pytest.raises(ConfigError, match="model.json"):
        DetectionModel.load(str(bad))
    with pytest.raises(ConfigError, match="no fitted detection model"):
        DetectionModel.load("no-such-profile")
    assert math.isfinite(DetectionModel.load("vga").range_for(0.5, 0.2, 25))
