import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from qrnav_prob.errors import MapError
from qrnav_prob.headings import Command, Heading
from qrnav_prob.layout import route_commands
from qrnav_prob.mapfile import load_map, parse_map

DATA = Path(__file__).parent / "data"


def seed_rows():
    lines = [ln for ln in (DATA / "diem_seed_transitions.csv").read_text().splitlines() if not ln.startswith("#")]
    return list(csv.DictReader(lines))


def test_all_160_seed_entries_match_the_derivation(diem):
    rows = seed_rows()
    assert len(rows) == 160
    for r in rows:
        got = diem.next_state(r["node"], Heading[r["heading"]], Command(r["command"]))
        want = None if r["next_node"] == "-" else (r["next_node"], Heading[r["next_heading"]])
        assert got == want, r


def test_examples_from_the_mission(diem):
    assert diem.next_state("A", Heading.NORTH, Command.STRAIGHTON) == ("C", Heading.NORTH)
    assert diem.next_state("C", Heading.NORTH, Command.RIGHT) == ("D", Heading.EAST)
    assert diem.next_state("I", Heading.NORTH, Command.STRAIGHTON) is None
    assert diem.next_state("A", Heading.NORTH, Command.STOP) is None


def test_approach_points_follow_the_arrival_side(diem):
    assert diem.approach_point("C", Heading.SOUTH) == (0.05, -0.03)  # UP
    assert diem.approach_point("C", Heading.WEST) == (-2.99, -1.33)  # DX
    assert diem.approach_point("C", Heading.NORTH) == (-6.14, 0.04)  # DOWN


def test_frame_convention(diem, grid3):
    assert diem.heading_yaw(Heading.NORTH) == pytest.approx(0.0)
    assert diem.heading_yaw(Heading.EAST) == pytest.approx(-math.pi / 2)
    assert grid3.heading_yaw(Heading.NORTH) == pytest.approx(math.pi / 2)
    assert grid3.heading_yaw(Heading.EAST) == pytest.approx(0.0)
    yaws = np.array([0.1, -1.5, 3.1, -3.1, 1.6])
    assert diem.heading_of_yaw(yaws).tolist() == [0, 1, 2, 2, 3]


def test_state_of_poses_at_and_between_nodes(diem):
    # at the DOWN approach of C heading NORTH: (C, NORTH)
    s = diem.state_index(np.array([-6.14]), np.array([0.04]), np.array([0.0]))[0]
    assert diem.state_name(s) == ("C", Heading.NORTH)
    # mid corridor A-C: going NORTH the next node is C, going SOUTH it is A
    s = diem.state_index(np.array([-13.0, -13.0]), np.array([0.3, 0.3]), np.array([0.0, math.pi]))
    assert [diem.state_name(i) for i in s] == [("C", Heading.NORTH), ("A", Heading.SOUTH)]
    assert diem.state_index(np.array([-13.0]), np.array([-5.0]), np.array([0.0]))[0] == -1  # in a wall


def test_both_maps_route_every_arrival_to_stop(any_map):
    commands = route_commands(any_map, any_map.stop_node)
    for state in any_map.arrival_states():
        node, heading = state
        for _ in range(50):
            c = commands[(node, heading)]
            if c == Command.STOP:
                break
            node, heading = any_map.next_state(node, heading, c)
        assert node == any_map.stop_node


def test_signs_cover_every_arrival_and_payloads_repeat(any_map):
    sides = {(s.node, s.side) for s in any_map.signs}
    for node, heading in any_map.arrival_states():
        assert (node, any_map.arrival_sides[heading]) in sides
    payloads = [s.payload for s in any_map.signs]
    assert len(set(payloads)) < len(payloads)


def test_grid3_differs_in_shape(grid3, diem):
    assert len(grid3.nodes) == 9 and grid3.neighbour("E", Heading.NORTH) == "H"
    assert grid3.n_states == 36 and diem.n_states == 40


# ---- bad maps are refused at load with one line -------------------------------------------


def refuse(data, tmp_path, *needles):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(MapError) as err:
        load_map(path)
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg, msg
    for n in needles:
        assert n in msg, msg
    return msg


def test_unknown_node_in_edge(diem_data, tmp_path):
    diem_data["adjacency"][0] = ["A", "NORTH", "Q"]
    refuse(diem_data, tmp_path, "adjacency[0][2]", "unknown node 'Q'")


def test_unknown_heading(diem_data, tmp_path):
    diem_data["adjacency"][1] = ["C", "NORHT", "E"]
    refuse(diem_data, tmp_path, "adjacency[1][1]", "'NORHT'", "did you mean 'NORTH'")


def test_missing_approach_point(diem_data, tmp_path):
    del diem_data["nodes"]["C"]["approach"]["DOWN"]
    refuse(diem_data, tmp_path, "nodes.C.approach", "missing approach point 'DOWN'", "heading NORTH")


def test_sign_outside_free_space(diem_data, tmp_path):
    diem_data["signs"][3]["pose"] = [-13.0, -5.0, 0.0]
    refuse(diem_data, tmp_path, "signs[3].pose", "outside the corridors' free space")


def test_sign_facing_a_wall(diem_data, tmp_path):
    sign = diem_data["signs"][0]  # A/UP, near the corridor's south-west wall
    sign["pose"] = [-10.0, 0.8, 90.0]
    refuse(diem_data, tmp_path, "signs[0].pose", "faces a wall")


@pytest.mark.parametrize("value, what", [("abc", "expected a number"), (float("nan"), "finite"),
                                         (float("inf"), "finite"), (None, "expected a number")])
def test_bad_coordinate(diem_data, tmp_path, value, what):
    diem_data["nodes"]["E"]["centre"] = [value, 0.0]
    refuse(diem_data, tmp_path, "nodes.E.centre[0]", what)


def test_duplicate_node(tmp_path):
    text = (Path(__file__).parent.parent / "maps" / "diem.yaml").read_text()
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("C: {centre"))
    text = text.replace(line, line + "\n" + line, 1)
    path = tmp_path / "dup.yaml"
    path.write_text(text)
    with pytest.raises(MapError, match=r"nodes\.C: duplicate key 'C'"):
        load_map(path)


def test_unknown_key_suggests(diem_data, tmp_path):
    diem_data["corridor"] = diem_data.pop("corridors")
    msg = refuse(diem_data, tmp_path, "unknown key 'corridor'", "did you mean 'corridors'")
    assert msg.count("\n") == 0


def test_table_contradicting_adjacency(diem_data, tmp_path):
    diem_data["tables"] = {"NORTH": {"STRAIGHTON": {"A": "C", "B": "F"}}}
    refuse(diem_data, tmp_path, "tables.NORTH.STRAIGHTON.B", "table says F but the adjacency gives D")


def test_table_agreeing_with_adjacency_is_accepted(diem_data):
    diem_data["tables"] = {"NORTH": {"STRAIGHTON": {"A": "C", "I": None}}, "EAST": {"RIGHT": {"C": "A"}}}
    assert parse_map(diem_data, "inline").name == "DIEM"


def test_inconsistent_edges(diem_data, tmp_path):
    diem_data["adjacency"].append(["A", "NORTH", "E"])
    refuse(diem_data, tmp_path, "already has neighbour 'C'")


def test_approach_point_in_a_wall(diem_data, tmp_path):
    diem_data["nodes"]["A"]["approach"]["UP"] = [-13.0, -5.0]
    refuse(diem_data, tmp_path, "nodes.A.approach.UP", "outside")


def test_bad_yaml_syntax(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\n")
    with pytest.raises(MapError, match="YAML syntax error"):
        load_map(path)


def test_missing_file(tmp_path):
    with pytest.raises(MapError, match="no such file"):
        load_map(tmp_path / "nope.yaml")


def test_free_space_lookups_agree_with_plain_python(diem):
    """contains() (flat raster look-ups) and the lidar fan against one point at a time, NaN and far points too."""
    free = diem.free
    rng = np.random.default_rng(5)
    x = rng.uniform(free.x_min - 2, free.x_max + 2, 3000)
    y = rng.uniform(free.y_min - 2, free.y_max + 2, 3000)
    x[:5] = [np.nan, np.inf, -np.inf, 0.0, np.nan]
    y[:5] = [0.0, 0.0, 0.0, np.nan, np.nan]
    got = free.contains(x, y)
    expected = [bool(np.isfinite(a) and np.isfinite(b) and free.contains_point(a, b))
                for a, b in zip(x, y, strict=True)]
    assert got.tolist() == expected and 100 < got.sum() < 2900
    # labels and line of sight use the same clamped look-up: off the raster is outside for them too
    assert ((diem.state_index(x, y, np.zeros_like(x)) >= 0) == got).all()
    from qrnav_prob.estimation.likelihood import SightingModel

    assert not SightingModel(diem).visibility.line_of_sight(0, x[~got], y[~got]).any()
    # the lidar: the first step along each ray that leaves free space, one sample per cell
    px, py = diem.approach_point("C", Heading.NORTH)
    angles = np.linspace(-np.pi, np.pi, 24, endpoint=False)
    fan = free.clearances(px, py, angles, 3.0)
    for a, d in zip(angles, fan, strict=True):
        steps = np.arange(0.0, 3.0, free.resolution)
        bad = [s for s in steps if not free.contains_point(px + s * np.cos(a), py + s * np.sin(a))]
        assert d == pytest.approx(bad[0] if bad else 3.0)
    assert fan.min() < 1.5 and fan.max() == 3.0  # walls on some sides, open corridor on others


def test_a_cloud_is_wholly_free_exactly_when_each_point_is_and_a_box_in_sight_means_every_point_in_it_is(diem):
    """The filters' shortcuts for compact clouds: one compiled pass for "all free", one raster window for "all in
    sight" (instead of a look-up per particle)."""
    from qrnav_prob.estimation.likelihood import SightingModel

    sensor, free, rng = SightingModel(diem), diem.free, np.random.default_rng(8)
    answers = {"free": set(), "seen": set()}
    for _ in range(400):
        sign = int(rng.integers(len(diem.signs)))
        centre = np.array([diem.signs[sign].x, diem.signs[sign].y]) + rng.normal(0, 1.5, 2)
        for dtype in (np.float64, np.float32):
            pts = (centre + rng.normal(0, rng.uniform(0.01, 0.4), (300, 2))).astype(dtype)
            x, y = pts[:, 0], pts[:, 1]  # (strided views, as the filter passes its pose columns)
            whole_free = free.contains_all(x, y)
            whole_seen = sensor.visibility.sees_from_box(sign, x.min(), x.max(), y.min(), y.max())
            answers["free"].add(whole_free)
            answers["seen"].add(whole_seen)
            assert whole_free == bool(free.contains(x, y).all())
            assert not whole_seen or sensor.visibility.line_of_sight(sign, x, y).all()
    assert answers == {"free": {True, False}, "seen": {True, False}}  # both answers were exercised
    x, y = diem.nodes["C"].centre
    assert free.contains_all(np.array([x]), np.array([y])) and free.contains_all(np.zeros(0), np.zeros(0))
    assert not free.contains_all(np.array([x, np.nan]), np.array([y, y]))  # NaN is outside, as contains() says
    assert not free.contains_all(np.array([x, 1e9]), np.array([y, -1e9]))  # ... and so is off the raster


def test_free_space_needs_a_border_of_non_free_cells():
    """The clamped raster look-ups answer 'outside' from the border cells, so a map may not fill them."""
    from qrnav_prob.freespace import Corridor, FreeSpace

    square = Corridor("c", np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="margin 0.05 m must be at least two cells"):
        FreeSpace([square], resolution_m=0.05, margin_m=0.05)
    free = FreeSpace([square], resolution_m=0.05, margin_m=0.1)
    assert not free.raster[[0, -1], :].any() and not free.raster[:, [0, -1]].any()
    assert free.contains(np.array([1.0, -5.0, 9.0, np.nan]), np.array([0.5, 0.5, 0.5, 0.5])).tolist() == [
        True, False, False, False]
