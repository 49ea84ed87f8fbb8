"""Seeded fuzzing of every input surface the project ships: map files, payloads, the sightings JSON (and what it
does to a belief), image messages, the command line. Each case ends in a value or in a one-line QrnavError, never
in another exception; bounded in examples (derandomised: the same cases every run) and in memory."""

from __future__ import annotations

import contextlib
import io
import json
import math
import resource
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qrnav_prob.cli import main
from qrnav_prob.errors import QrnavError
from qrnav_prob.estimation import make_estimator
from qrnav_prob.headings import Command
from qrnav_prob.mapfile import load_map
from qrnav_prob.payload import parse_payload

MAPS = Path(__file__).resolve().parents[1] / "maps"
GRID3 = (MAPS / "grid3.yaml").read_text()
FUZZ = settings(derandomize=True, deadline=None, max_examples=150,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
MEMORY_BOUND_MB = 400  # peak resident growth over a whole fuzz test

HOSTILE_TOKENS = ["1e308", "-1e308", ".nan", ".inf", "-.inf", "0", "-1", "''", "~", "[]", "{}", "&a [*a]", "*a",
                  "!!python/object:os.system", "\x00", "\u0085", "99999999999999999999", "[[[[[[[[", "'A'", "Z"]


def _one_line(exc: QrnavError) -> None:
    text = str(exc)
    assert text and "\n" not in text and len(text) < 600, text


@contextlib.contextmanager
def _memory_bound():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    yield
    grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024 - before
    assert grown < MEMORY_BOUND_MB, f"peak resident memory grew {grown:.0f} MB"


@st.composite
def mutated_map(draw):
    """GRID3's YAML with a few lines deleted, duplicated or given a hostile value."""
    lines = GRID3.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["delete", "duplicate", "value", "garble"]))
        if action == "delete":
            del lines[i]
        elif action == "duplicate":
            lines.insert(i, lines[i])
        elif action == "value" and ":" in lines[i]:
            key = lines[i].split(":", 1)[0]
            lines[i] = f"{key}: {draw(st.sampled_from(HOSTILE_TOKENS))}"
        else:
            j = draw(st.integers(0, max(len(lines[i]) - 1, 0)))
            lines[i] = lines[i][:j] + draw(st.text(max_size=4)) + lines[i][j + 1:]
        if not lines:
            break
    return "\n".join(lines)


@FUZZ
@given(mutated_map())
def test_a_map_file_loads_or_is_refused_in_one_line(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("maps") / "m.yaml"
    path.write_bytes(text.encode("utf-8", "replace"))
    with _memory_bound():
        try:
            model = load_map(str(path))
        except QrnavError as exc:
            _one_line(exc)
            return
    assert model.nodes and model.signs  # what loads is a whole map
    assert model.stop_node is None or model.stop_node in model.nodes  # (optional: the signs say where STOP is)


@FUZZ
@given(st.one_of(st.text(max_size=80), st.binary(max_size=40).map(lambda b: b.decode("latin-1")),
                 st.sampled_from(["LEFT", " go-back ", "C:STOP", "R\u0131GHT", "\u017fTOP", "LEFT\u0085"])))
def test_a_payload_is_a_command_or_nothing(text):
    parsed = parse_payload(text)
    if parsed is not None:
        assert parsed.command in Command and text.isascii()


SIGHTING = {"payload": "STRAIGHTON", "range_m": 1.7, "bearing_rad": 0.2, "range_sigma_m": 0.03,
            "bearing_sigma_rad": 0.01, "sign_yaw_rad": 0.3, "sign_yaw_sigma_rad": 0.05, "yaw_ambiguous": True}
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                    st.sampled_from([1e300, 1e-300, -0.0, 0.0]), st.text(max_size=5), st.none(), st.booleans())


@st.composite
def sightings_message(draw):
    records = []
    for _ in range(draw(st.integers(0, 4))):
        s = dict(SIGHTING)
        for key in draw(st.lists(st.sampled_from(sorted(SIGHTING)), max_size=3)):
            if draw(st.booleans()):
                s[key] = draw(NUMBERS if key != "payload" else st.one_of(st.text(max_size=12), NUMBERS))
            else:
                s.pop(key, None)
        records.append(s)
    msg = {"stamp": draw(NUMBERS), "sightings": records}
    text = json.dumps(msg, allow_nan=True)
    if draw(st.booleans()):  # and raw garbling of the text
        i = draw(st.integers(0, len(text)))
        text = text[:i] + draw(st.text(max_size=6)) + text[i:]
    return text


@pytest.fixture(scope="module")
def grid3_pf():
    return make_estimator("pf", load_map("grid3"), np.random.default_rng(0), n_particles=300)


@FUZZ
@given(sightings_message())
def test_a_sightings_message_is_read_or_refused_and_never_poisons_the_belief(grid3_pf, text):
    from qrnav_prob.ros.conversions import parse_frame

    try:
        records, payloads = parse_frame(text, 12.0)
    except QrnavError as exc:
        _one_line(exc)
        return
    assert all(isinstance(p, str) for p in payloads)
    for z in records:
        try:
            grid3_pf.update(z)
        except QrnavError as exc:
            _one_line(exc)
    b = grid3_pf.belief()
    assert np.isfinite(b.distribution).all() and math.isclose(float(b.distribution.sum()), 1.0, rel_tol=1e-6)
    assert np.isfinite(b.mean).all()


@pytest.fixture(scope="module")
def grid3_tracked_pf():
    """A tracked belief that fuses every scan it is given (no motion gate)."""
    from qrnav_prob.estimation import EstimatorConfig, Pose2D
    from qrnav_prob.estimation.scan_model import ScanModelConfig

    model = load_map("grid3")
    est = make_estimator("pf", model, np.random.default_rng(0), EstimatorConfig(scan=ScanModelConfig(min_d=0.0,
                                                                                                    min_a=0.0)),
                         n_particles=300)
    x, y = model.approach_point(*model.arrival_states()[0])
    est.set_pose(Pose2D(x, y, 0.0), np.diag([0.1, 0.1, 0.05]))
    return est


F32 = st.floats(width=32, allow_nan=True, allow_infinity=True)


def _mostly(lo: float, hi: float):
    """float32 values, mostly plausible ones in [lo, hi], the rest anything (NaN and infinities included)."""
    return st.one_of(st.floats(lo, hi, width=32), st.floats(lo, hi, width=32), F32)


@FUZZ
@given(st.lists(_mostly(0.0, 15.0), max_size=300), _mostly(-4.0, 4.0), _mostly(0.0078125, 0.125), _mostly(0.0, 0.25),
       _mostly(5.0, 20.0), _mostly(-4.0, 4.0))
def test_a_laser_scan_message_is_a_scan_or_refused_and_never_poisons_the_belief(grid3_tracked_pf, ranges, angle_min,
                                                                                increment, range_min, range_max,
                                                                                mount_yaw):
    from sensor_msgs.msg import LaserScan

    from qrnav_prob.ros.conversions import scan_to_robot

    msg = LaserScan(ranges=ranges, angle_min=angle_min, angle_increment=increment, range_min=range_min,
                    range_max=range_max)
    try:
        grid3_tracked_pf.scan_update(scan_to_robot(msg, mount_yaw if math.isfinite(mount_yaw) else 0.0))
    except QrnavError as exc:
        _one_line(exc)
    b = grid3_tracked_pf.belief()
    assert np.isfinite(b.distribution).all() and math.isclose(float(b.distribution.sum()), 1.0, rel_tol=1e-6)
    assert np.isfinite(b.mean).all() and np.isfinite(grid3_tracked_pf.weights).all()


@FUZZ
@given(st.sampled_from(["bgr8", "rgb8", "mono8", "bgra8", "rgba8", "16UC1", "", "BGR8 "]),
       st.integers(-2, 5000), st.integers(-2, 5000), st.integers(-1, 20000), st.integers(0, 200000))
def test_a_raw_image_message_is_a_frame_or_refused(encoding, height, width, step, size):
    from qrnav_prob.ros.images import image_to_bgr

    with _memory_bound():
        try:
            img = image_to_bgr(encoding, height, width, step, bytes(size), max_pixels=1280 * 720)
        except QrnavError as exc:
            _one_line(exc)
            return
    assert img.shape[:2] == (height, width)


@FUZZ
@given(st.one_of(st.binary(max_size=300),
                 st.builds(lambda w, h: b"\x89PNG\r\n\x1a\n" + b"\x00\x00\x00\rIHDR" + w.to_bytes(4, "big")
                           + h.to_bytes(4, "big") + b"\x08\x02\x00\x00\x00" + bytes(20),
                           st.integers(0, 2**31 - 1), st.integers(0, 2**31 - 1))))
def test_a_compressed_image_message_is_a_frame_or_refused_before_decoding(data):
    from qrnav_prob.ros.images import compressed_to_bgr

    with _memory_bound():
        try:
            compressed_to_bgr("png", data, max_pixels=1280 * 720)
        except QrnavError as exc:
            _one_line(exc)


CLI_WORDS = ["map", "check", "show", "next", "layout", "decode", "grid3", "diem", "tee", "A", "C", "NORTH", "UP",
             "LEFT", "STOP", "--stop", "--size", "--ids", "--png", "0.2", "nan", "-1", "1e309", "", "--", "-",
             "/dev/zero", "/nonexistent.yaml", "\x00", "--help-me"]


@settings(derandomize=True, deadline=None, max_examples=80)
@given(st.lists(st.sampled_from(CLI_WORDS), min_size=1, max_size=6))
def test_the_command_line_answers_or_refuses_in_one_line(argv):
    if "--png" in argv or "decode" in argv and any(w.startswith("/") for w in argv):
        argv = [w for w in argv if w != "--png"]  # no pictures written from a fuzz run
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: usage and one error line, exit 2
            code = exc.code
    assert code in (0, 2), (argv, code, err.getvalue())
    if code == 2:
        lines = [line for line in err.getvalue().splitlines() if line.strip()]
        assert lines and (len(lines) == 1 or lines[0].startswith("usage:")), (argv, err.getvalue())
