"""Cardinal headings and sign commands, and how a command turns a heading.

Headings are indexed clockwise (NORTH=0, EAST=1, SOUTH=2, WEST=3) so that a
right turn is +1 and a left turn is -1 modulo 4, whatever axes a map assigns
to NORTH and EAST.
"""

from __future__ import annotations

from enum import IntEnum, StrEnum


class Heading(IntEnum):
    NORTH = 0
    EAST = 1
    SOUTH = 2
    WEST = 3

    def turned(self, quarter_turns_clockwise: int) -> Heading:
        return Heading((int(self) + quarter_turns_clockwise) % 4)

    @property
    def opposite(self) -> Heading:
        return self.turned(2)


class Command(StrEnum):
    STRAIGHTON = "STRAIGHTON"
    RIGHT = "RIGHT"
    GOBACK = "GOBACK"
    LEFT = "LEFT"
    STOP = "STOP"

    @property
    def quarter_turns_clockwise(self) -> int | None:
        """How the command turns the heading; None for STOP (no motion)."""
        return _TURNS[self]


_TURNS = {
    Command.STRAIGHTON: 0,
    Command.RIGHT: 1,
    Command.GOBACK: 2,
    Command.LEFT: -1,
    Command.STOP: None,
}

MOVE_COMMANDS = (Command.STRAIGHTON, Command.RIGHT, Command.GOBACK, Command.LEFT)
