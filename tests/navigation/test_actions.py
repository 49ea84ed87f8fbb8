import math

import numpy as np

from qrnav_prob.navigation.actions import explore_direction

FAN = np.linspace(-math.pi, math.pi, 16, endpoint=False)


def fan_with(**open_at):
    """A fan 0.5 m everywhere except the given directions (degrees -> metres)."""
    clear = np.full(len(FAN), 0.5)
    for deg, metres in open_at.items():
        diff = np.radians(float(deg.lstrip("d"))) - FAN
        clear[int(np.argmin(np.abs(np.arctan2(np.sin(diff), np.cos(diff)))))] = metres
    return clear


def test_goes_on_ahead_when_ahead_is_open():
    assert explore_direction(FAN, fan_with(d0=9.0, d180=12.0)) == 0.0


def test_prefers_a_side_to_going_back_the_way_it_came():
    """At a corridor end facing a wall: the side corridor (8 m), not back along the corridor (12 m)."""
    assert math.isclose(explore_direction(FAN, fan_with(d90=8.0, d180=12.0)), math.pi / 2)


def test_turns_back_only_at_a_dead_end():
    assert math.isclose(abs(explore_direction(FAN, fan_with(d180=12.0))), math.pi)
