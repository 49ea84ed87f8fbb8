import dataclasses
import math

import numpy as np

from qrnav_prob.headings import Heading
from qrnav_prob.navigation.actions import DriveForward, DriveTo, Rotate, Wait
from qrnav_prob.navigation.baseline import BaselineNavigator, find_nearest_point
from qrnav_prob.navigation.decisions import NavState, Reading
from qrnav_prob.navigation.discovery import discovery_sequence
from qrnav_prob.navigation.navigator import Navigator
from qrnav_prob.records import Belief, Sighting, SignAssociation


def belief_at(model, x, y, yaw, p=0.99, global_uncertainty=False):
    s = int(model.state_index(np.array([x]), np.array([y]), np.array([yaw]))[0])
    node, heading = model.state_name(s)
    dist = np.zeros(model.n_states)
    dist[s] = p
    names = list(model.state_names)
    return Belief(node, heading.name, p, dist, names, np.array([x, y, yaw]), np.eye(3) * 0.01, 1000.0, p >= 0.9,
                  global_uncertainty)


def reading(model, *keys_and_p, near=True):
    """An estimator's sign association: ('C/DOWN', 0.99), ...; near: read from within the node's radius."""
    index = {s.key: i for i, s in enumerate(model.signs)}
    p = {index[k]: p for k, p in keys_and_p}
    return SignAssociation(p, dict(p) if near else {k: 0.0 for k in p})


def at_approach(model, node, heading: Heading):
    """A navigator that is sure it stands at (node, heading)'s approach point, waiting for the sign."""
    nav = Navigator(model)
    x, y = model.approach_point(node, heading)
    b = belief_at(model, x, y, model.heading_yaw(heading))
    nav.start(0.0, b)
    nav.on_tick(0.1, b)
    assert nav.state == NavState.READING_SIGN
    return nav, b, (x, y, model.heading_yaw(heading))


def sighting_of(model, sign_key, pose):
    sign = next(s for s in model.signs if s.key == sign_key)
    dx, dy = sign.x - pose[0], sign.y - pose[1]
    return Sighting(sign.payload, math.hypot(dx, dy), math.atan2(dy, dx) - pose[2], 0.02, 0.005)


def test_discovery_has_the_original_angles_and_pauses():
    seq = discovery_sequence()
    assert isinstance(seq[0], Wait) and seq[0].seconds == 1.0
    rots = [(round(math.degrees(a.angle_rad), 1), a.pause_s, a.speed_rad_s) for a in seq[1:]]
    assert rots == [(22.5, 1.5, 1.57), (22.5, 1.5, 1.57), (-67.5, 1.5, 1.57), (-22.5, 1.5, 1.57), (45.0, 0.5, 1.57)]
    assert sum(a.angle_rad for a in seq[1:]) == 0.0  # back to the start heading


def test_acts_on_its_own_sign_when_sure(diem):
    nav = Navigator(diem)
    x, y = diem.approach_point("C", Heading.NORTH)
    b = belief_at(diem, x, y, 0.0)
    nav.start(0.0, b)
    plan = nav.on_tick(0.1, b)
    assert nav.state == NavState.READING_SIGN and isinstance(plan[0], Wait)
    plan = nav.on_sighting(0.5, sighting_of(diem, "C/DOWN", (x, y, 0.0)), b, reading(diem, ("C/DOWN", 0.99)))
    assert nav.state == NavState.DRIVING and isinstance(plan[0], DriveTo)
    assert (plan[0].node, plan[0].heading) == ("E", "NORTH")
    assert plan[0].waypoints[-1] == diem.approach_point("E", Heading.NORTH)


def test_never_executes_a_transition_on_a_guess(diem):
    nav = Navigator(diem)
    x, y = diem.approach_point("C", Heading.NORTH)
    unsure = belief_at(diem, x, y, 0.0, p=0.6)
    nav.start(0.0, unsure)
    assert nav.on_tick(0.1, unsure) is None
    z = sighting_of(diem, "C/DOWN", (x, y, 0.0))
    # STRAIGHTON, but from C's DOWN side (-> E) or D's (-> F): two outcomes, neither sure enough
    assert nav.on_sighting(0.5, z, unsure, reading(diem, ("C/DOWN", 0.6), ("D/DOWN", 0.39))) is None
    assert nav.on_sighting(0.6, z, unsure, reading(diem, ("C/DOWN", 0.96))) is None  # just below 0.97
    assert nav.transitions == [] and nav.state == NavState.LOCALISING
    plan = nav.on_done(12.0, unsure)  # still unsure after looking around: gather evidence
    assert isinstance(plan[0], Rotate | Wait | DriveForward) and nav.transitions == []


def test_a_transition_takes_the_stricter_threshold(diem):
    """Sure of the node at 0.97 suffices to wait for its sign; its command is executed only at 0.99."""
    nav, b, pose = at_approach(diem, "C", Heading.NORTH)
    z = sighting_of(diem, "C/DOWN", pose)
    assert nav.on_sighting(0.5, z, b, reading(diem, ("C/DOWN", 0.985))) is None
    assert nav.transitions == [] and nav.state == NavState.READING_SIGN
    nav.on_sighting(0.6, z, b, reading(diem, ("C/DOWN", 0.99)))
    assert [t.next_node for t in nav.transitions] == ["E"] and nav.state == NavState.DRIVING
    lax, b, pose = at_approach(diem, "C", Heading.NORTH)
    lax.config = dataclasses.replace(lax.config, transition_threshold=0.6)  # never below confidence_threshold
    assert lax.on_sighting(0.5, z, b, reading(diem, ("C/DOWN", 0.96))) is None and lax.transitions == []
    lax.on_sighting(0.6, z, b, reading(diem, ("C/DOWN", 0.97)))
    assert [t.next_node for t in lax.transitions] == ["E"]


def test_a_sign_of_another_node_is_not_obeyed(diem):
    nav, b, pose = at_approach(diem, "C", Heading.NORTH)
    # a STRAIGHTON read where no sign of C is: the estimator finds no sign it can be at this node
    z = Sighting("STRAIGHTON", 3.0, 1.2, 0.02, 0.005)
    assert nav.on_sighting(0.5, z, b, SignAssociation()) is None and nav.state == NavState.READING_SIGN
    # nor a sign whose command is not the one read (an association that does not fit the payload)
    assert nav.on_sighting(0.6, z, b, reading(diem, ("C/UP", 0.99))) is None and nav.transitions == []


def test_signs_that_lead_to_the_same_outcome_add_up(diem):
    """Put down facing one of G's three STOP signs: which one is unknown, that it is a STOP at G is certain."""
    nav = Navigator(diem)
    x, y = diem.approach_point("G", Heading.NORTH)
    b = belief_at(diem, x, y, 0.0, p=0.34)  # the heading label is split three ways
    nav.start(0.0, b)
    z = sighting_of(diem, "G/DOWN", (x, y, 0.0))
    plan = nav.on_sighting(1.0, z, b, reading(diem, ("G/DOWN", 0.34), ("G/UP", 0.33), ("G/DX", 0.32)))
    assert nav.transitions[0].probability == 0.99 and nav.transitions[0].command == "STOP"
    assert plan == [drive_to_centre(diem, "G", (x, y))]  # the approach point lies near G's edge: drive in first
    assert nav.on_done(9.0, b) == [] and nav.state == NavState.STOPPED and nav.stop_reason == "STOP at G"


def drive_to_centre(model, node, xy):
    centre = model.nodes[node].centre
    return DriveTo((centre,), math.atan2(centre[1] - xy[1], centre[0] - xy[0]), node, "NORTH")


def test_a_stop_read_near_the_nodes_edge_ends_in_the_node(diem):
    """The mission ends within the node: from its edge the robot drives in to the centre; close enough, it stops
    where it is; a drive in that fails, or a kidnap on the way, are handled (stop there; start over)."""
    cx, cy = diem.nodes["G"].centre
    for failed in (False, True):
        nav = Navigator(diem)
        b = belief_at(diem, cx - 3.0, cy, 0.0)
        nav.start(0.0, b)
        z = sighting_of(diem, "G/DOWN", (cx - 3.0, cy, 0.0))
        plan = nav.on_sighting(1.0, z, b, reading(diem, ("G/DOWN", 0.99)))
        assert plan == [drive_to_centre(diem, "G", (cx - 3.0, cy))] and nav.state == NavState.DRIVING
        assert nav.on_sighting(2.0, sighting_of(diem, "G/DOWN", (cx - 2.0, cy, 0.0)), b,
                               reading(diem, ("G/DOWN", 0.99))) is None  # on its way in: no second STOP
        assert nav.resume(2.5, b) == plan
        assert (nav.on_goal_failed(5.0, b) if failed else nav.on_done(5.0, b)) == []
        assert nav.state == NavState.STOPPED and nav.stop_reason == "STOP at G" and len(nav.transitions) == 1
    nav = Navigator(diem)
    near = belief_at(diem, cx - 1.0, cy, 0.0)
    nav.start(0.0, near)
    assert nav.on_sighting(1.0, sighting_of(diem, "G/DOWN", (cx - 1.0, cy, 0.0)), near,
                           reading(diem, ("G/DOWN", 0.99))) == []
    assert nav.state == NavState.STOPPED
    nav = Navigator(diem)
    b = belief_at(diem, cx - 3.0, cy, 0.0)
    nav.start(0.0, b)
    nav.on_sighting(1.0, sighting_of(diem, "G/DOWN", (cx - 3.0, cy, 0.0)), b, reading(diem, ("G/DOWN", 0.99)))
    nav.on_kidnapped(2.0)
    assert nav.state == NavState.KIDNAPPED and nav.on_done(3.0, b) is None
    assert nav.on_released(4.0, b) and nav.state != NavState.STOPPED


def test_a_sure_sign_read_from_afar_is_approached_before_it_is_obeyed(diem):
    """Sure it is a STOP of G, not that the robot is within G's radius: turn to it, drive up, read again."""
    nav = Navigator(diem)
    b = belief_at(diem, 33.0, -0.9, 0.0, p=0.4)
    nav.start(0.0, b)
    z = Sighting("STOP", 3.6, 0.2, 0.03, 0.005)
    far = reading(diem, ("G/DOWN", 0.5), ("G/UP", 0.49), near=False)
    plan = nav.on_sighting(1.0, z, b, far)
    assert nav.state == NavState.APPROACHING and nav.transitions == []
    assert plan == [Rotate(0.2, 0.0), DriveForward(3.6 - nav.config.approach_standoff_m, explore=False)]
    assert nav.on_sighting(1.5, z, b, far) is None  # already on its way
    assert nav.on_done(9.0, b) == [Wait(nav.config.sign_wait_s)] and nav.state == NavState.READING_SIGN
    nav.on_sighting(10.0, z, b, reading(diem, ("G/DOWN", 0.5), ("G/UP", 0.49)))
    assert nav.state == NavState.DRIVING and nav.transitions[0].probability == 0.99  # in to G's centre
    assert nav.on_done(20.0, b) == [] and nav.state == NavState.STOPPED


def test_an_approach_that_ends_sure_of_the_signs_node_obeys_the_sign(diem):
    """The camera does not repeat a payload: arriving in front of the sign, sure of its node, is the reading."""
    nav = Navigator(diem)
    nav.start(0.0, belief_at(diem, 33.0, -0.9, 0.0, p=0.4))
    far = reading(diem, ("G/DOWN", 0.5), ("G/UP", 0.49), near=False)
    nav.on_sighting(1.0, Sighting("STOP", 3.6, 0.2, 0.03, 0.005), belief_at(diem, 33.0, -0.9, 0.0, p=0.4), far)
    assert nav.state == NavState.APPROACHING
    cx, cy = diem.nodes["G"].centre
    assert nav.on_done(9.0, belief_at(diem, cx - 0.5, cy, 0.0)) == []
    assert nav.state == NavState.STOPPED and nav.stop_reason == "STOP at G"
    assert nav.transitions[0].probability == 0.99
    # an approach that ends unsure (or at another node) reads the sign again, as before
    nav = Navigator(diem)
    nav.start(0.0, belief_at(diem, 33.0, -0.9, 0.0, p=0.4))
    nav.on_sighting(1.0, Sighting("STOP", 3.6, 0.2, 0.03, 0.005), belief_at(diem, 33.0, -0.9, 0.0, p=0.4), far)
    assert nav.on_done(9.0, belief_at(diem, cx - 0.5, cy, 0.0, p=0.6)) == [Wait(nav.config.sign_wait_s)]


def test_sure_of_the_node_with_a_split_heading_waits_for_its_sign(diem):
    """Turning at a node splits the (node, heading) label; the node is what decides waiting there."""
    nav = Navigator(diem)
    x, y = diem.approach_point("E", Heading.NORTH)
    b = belief_at(diem, x, y, math.radians(44.0), p=0.5)
    b.distribution[diem.state_number("E", Heading.WEST)] = 0.49
    assert b.node_probability() == 0.99
    nav.start(0.0, b)
    assert nav.on_tick(0.1, b) == [Wait(nav.config.sign_wait_s)] and nav.state == NavState.READING_SIGN


def test_no_sign_starts_discovery_and_stop_ends(diem):
    nav, b, pose = at_approach(diem, "G", Heading.NORTH)
    plan = nav.on_done(2.0, b)
    assert nav.state == NavState.DISCOVERY and plan == discovery_sequence()
    nav.on_sighting(3.0, sighting_of(diem, "G/DOWN", pose), b, reading(diem, ("G/DOWN", 0.99)))
    assert nav.state == NavState.DRIVING and not nav.finished  # the approach point is 2.75 m out: drive in
    nav.on_done(9.0, b)
    assert nav.state == NavState.STOPPED and nav.finished and "STOP" in nav.stop_reason


def test_dead_end_is_handled_safely(grid3):
    nav, b, pose = at_approach(grid3, "A", Heading.WEST)  # A is the south-west corner
    sign = next(s for s in grid3.signs if s.node == "A" and s.side == "E")
    from qrnav_prob.headings import Command

    for _ in range(3):
        nav._execute(1.0, sign, Command.STRAIGHTON, 0.99, Reading(1.0, 0.0), b)  # west of A there is nothing
    assert nav.state == NavState.STOPPED and "dead end" in nav.stop_reason


def test_kidnap_cancels_and_release_relocalises(diem):
    nav, b, pose = at_approach(diem, "C", Heading.NORTH)
    nav.on_sighting(0.5, sighting_of(diem, "C/DOWN", pose), b, reading(diem, ("C/DOWN", 0.99)))
    assert nav.on_kidnapped(3.0) == [] and nav.state == NavState.KIDNAPPED
    assert nav.on_sighting(4.0, sighting_of(diem, "C/DOWN", pose), b, reading(diem, ("C/DOWN", 0.99))) is None
    plan = nav.on_released(8.0, belief_at(diem, pose[0], pose[1], 0.0, p=0.05, global_uncertainty=True))
    assert nav.state == NavState.LOCALISING and plan == discovery_sequence()


def test_baseline_uses_the_nearest_point_and_repeats_the_leg(diem):
    assert find_nearest_point(diem, -6.0, 0.1) == "C"
    x, y = diem.approach_point("C", Heading.NORTH)
    base = BaselineNavigator(diem, (x, y, 0.0), Heading.NORTH)
    b = belief_at(diem, x, y, 0.0)
    base.start(0.0, b)
    leg = base.on_sighting(1.0, Sighting("STRAIGHTON", 2.0, 0.1, 0.02, 0.01), b)[0]
    assert (leg.node, leg.heading) == ("E", "NORTH") and base.current == ("E", Heading.NORTH)
    base.on_kidnapped(5.0)
    assert base.on_released(9.0, b) == [leg]  # "put back where it had been": the same leg again


def test_facing_across_a_corridor_drives_to_the_node_centre(diem):
    # heading EAST (-y) in the top corridor between A and C: bound for the nearer node, which has no SX side
    nav = Navigator(diem)
    b = belief_at(diem, -8.0, 0.3, -math.pi / 2)
    assert (b.node, b.heading) == ("C", "EAST") and not diem.has_approach("C", Heading.EAST)
    nav.start(0.0, b)
    plan = nav.on_tick(0.1, b)
    assert isinstance(plan[0], DriveTo) and plan[0].waypoints[-1] == diem.nodes["C"].centre


def test_localised_past_its_sign_goes_back_to_the_approach_to_read_it(diem):
    """Localised at B's centre facing on: B's UP sign is behind. Discovery cannot see it; the approach can."""
    nav = Navigator(diem)
    cx, cy = diem.nodes["B"].centre
    b = belief_at(diem, cx + 2.0, cy, math.pi)  # drove past the UP approach point (x = cx + 2.95)
    nav.start(0.0, b)
    assert nav.on_tick(0.1, b) and nav.state == NavState.READING_SIGN
    plan = nav.on_done(2.0, b)
    for _ in range(nav.config.max_discoveries):
        assert nav.state == NavState.DISCOVERY
        plan = nav.on_done(20.0, b)
    assert nav.state == NavState.DRIVING and isinstance(plan[0], DriveTo)
    assert plan[0].waypoints[-1] == diem.approach_point("B", Heading.SOUTH)  # the nearer of B's two approaches
    assert plan[0].node == "B" and nav.transitions == []
    # arrived there, the sign is read as usual; a second failure there explores instead of looping
    ax, ay = diem.approach_point("B", Heading.SOUTH)
    there = belief_at(diem, ax, ay, diem.heading_yaw(Heading.SOUTH))
    assert nav.on_done(30.0, there) == [Wait(nav.config.sign_wait_s)]
    nav.on_done(32.0, there)
    for _ in range(nav.config.max_discoveries):
        plan = nav.on_done(50.0, there)
    assert nav.state == NavState.LOCALISING and isinstance(plan[0], (DriveForward, DriveTo))


def test_a_command_read_on_the_way_in_is_used_only_at_its_node(diem):
    """A sure sign of E read while driving to E is kept for the arrival; when the leg fails and the robot ends up
    driving to another node within the memory window, that command is not executed there (a new leg forgets
    it, and the arrival checks its node too)."""
    nav, b, pose = at_approach(diem, "C", Heading.NORTH)
    nav.on_sighting(0.5, sighting_of(diem, "C/DOWN", pose), b, reading(diem, ("C/DOWN", 0.99)))
    assert nav.state == NavState.DRIVING and nav._leg.node == "E"
    ex, ey = diem.approach_point("E", Heading.NORTH)
    on_the_way = belief_at(diem, ex - 2.5, ey, 0.0)
    nav.on_sighting(1.0, sighting_of(diem, "E/DOWN", (ex - 2.5, ey, 0.0)), on_the_way,
                    reading(diem, ("E/DOWN", 0.99), near=False))  # read from afar on the way in: kept
    nav.on_goal_failed(1.5, on_the_way)  # the leg fails (a person in the way): the robot localises again
    fx, fy = diem.approach_point("F", Heading.NORTH)
    towards_f = belief_at(diem, fx - 3.0, fy, 0.0)  # sure, in the corridor leading to F
    plan = nav.on_done(2.0, towards_f)
    assert nav.state == NavState.DRIVING and nav._leg.node == "F", plan
    nav.on_done(4.0, belief_at(diem, fx, fy, 0.0))  # arrived at F within command_memory_s of the E reading
    assert [t.node for t in nav.transitions] == ["C"]  # E's STRAIGHTON was not executed at F
    assert nav.state == NavState.READING_SIGN


def test_after_a_leg_only_the_sign_for_the_arrival_heading_is_obeyed(grid3):
    """Driving into E heading EAST, the camera reads E/W (left, the sign for eastbound arrivals) and E/N (ahead,
    for southbound ones): both say STRAIGHTON, to F and to B. The tables apply to the heading the leg arrived
    with: E/W decides, on the way in and at the approach; E/N is obeyed only once discovery has turned the robot."""
    ex, ey = grid3.approach_point("E", Heading.EAST)
    east = (ex, ey, 0.0)
    both = [("E/W", reading(grid3, ("E/W", 0.999))), ("E/N", reading(grid3, ("E/N", 0.999)))]

    def driving_into_e():
        nav = Navigator(grid3)
        nav.start(0.0, belief_at(grid3, ex - 3.0, ey, 0.0))
        plan = nav._drive(0.1, "E", Heading.EAST, via=None)
        assert nav.state == NavState.DRIVING and plan[0].heading == "EAST"
        return nav

    for order in (both, both[::-1]):  # read on the way in, in either order within the frame
        nav = driving_into_e()
        for key, signs in order:
            nav.on_sighting(0.5, sighting_of(grid3, key, east), belief_at(grid3, *east), signs)
        plan = nav.on_done(1.0, belief_at(grid3, *east))
        assert [(t.sign, t.next_node) for t in nav.transitions] == [("E/W", "F")], order
        assert (plan[0].node, plan[0].heading) == ("F", "EAST")

    nav = driving_into_e()
    nav.on_done(1.0, belief_at(grid3, *east))  # arrived with nothing read on the way in: waits for its sign
    assert nav.state == NavState.READING_SIGN
    assert nav.on_sighting(1.5, sighting_of(grid3, "E/N", east), belief_at(grid3, *east), both[1][1]) is None
    assert nav.transitions == [] and nav.state == NavState.READING_SIGN
    nav.on_sighting(1.6, sighting_of(grid3, "E/W", east), belief_at(grid3, *east), both[0][1])
    assert [(t.sign, t.next_node) for t in nav.transitions] == [("E/W", "F")]

    nav = driving_into_e()
    nav.on_done(1.0, belief_at(grid3, *east))
    nav.on_done(2.0, belief_at(grid3, *east))  # its own sign never came: discovery, where the sign read decides
    assert nav.state == NavState.DISCOVERY
    nav.on_sighting(3.0, sighting_of(grid3, "E/N", east), belief_at(grid3, *east), both[1][1])
    assert [(t.sign, t.next_node) for t in nav.transitions] == [("E/N", "B")]


def test_a_banned_leg_is_not_decided_again_at_once_from_where_the_robot_is(diem):
    """The leg C -> E failed twice (max_leg_failures 1): reading C's sign again, the navigator explores instead of
    driving it, and does not act at C again before that exploration ends (it had decided the same transition
    every tick: DIEM seed 2 trial 222 made 1064 transitions at I in a loop until its time ran out)."""
    nav, b, pose = at_approach(diem, "C", Heading.NORTH)
    for k in range(2):
        nav.on_sighting(1.0 + 10 * k, sighting_of(diem, "C/DOWN", pose), b, reading(diem, ("C/DOWN", 0.99)))
        assert nav.state == NavState.DRIVING and nav._leg.node == "E"
        nav.on_goal_failed(2.0 + 10 * k, b)  # blocked: back at C's approach, localising
        nav.on_tick(3.0 + 10 * k, b)
        assert nav.state == NavState.READING_SIGN
    plan = nav.on_sighting(25.0, sighting_of(diem, "C/DOWN", pose), b, reading(diem, ("C/DOWN", 0.99)))
    assert nav.state == NavState.LOCALISING and isinstance(plan[0], DriveForward)
    n = len(nav.transitions)
    for k in range(20):  # sure of C all the while: nothing is decided until the exploration is done
        assert nav.on_tick(25.1 + 0.1 * k, b) is None
    assert len(nav.transitions) == n and nav.state == NavState.LOCALISING


def test_after_its_last_approach_a_sure_sign_is_obeyed_from_where_the_approach_ended(diem):
    """Approaches are bounded (max_approaches); a reading during the last one's drive is not yet the answer: the
    sign is obeyed once that drive has brought the robot as near as it gets, never from where it began."""
    sign = next(s for s in diem.signs if s.key == "C/DOWN")
    nav = Navigator(diem)
    b = belief_at(diem, sign.x + 6.0 * math.cos(sign.yaw), sign.y + 6.0 * math.sin(sign.yaw), 0.0, p=0.4)
    nav.start(0.0, b)
    z = Sighting(sign.payload, 6.0, 0.1, 0.03, 0.005)
    far = reading(diem, ("C/DOWN", 0.99), near=False)
    for k in range(nav.config.max_approaches):
        assert nav.on_sighting(1.0 + 10 * k, z, b, far)[1].distance_m > 4.0 and nav.state == NavState.APPROACHING
        assert nav.on_sighting(2.0 + 10 * k, z, b, far) is None and nav.transitions == []  # still on its way
        assert nav.on_done(9.0 + 10 * k, b) == [Wait(nav.config.sign_wait_s)]
    plan = nav.on_sighting(30.0, z, b, far)
    assert [tr.sign for tr in nav.transitions] == ["C/DOWN"] and isinstance(plan[-1], DriveTo)
