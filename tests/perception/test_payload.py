import pytest

from qrnav_prob.headings import Command
from qrnav_prob.payload import parse_payload


@pytest.mark.parametrize("text, command, sign_id", [
    ("STRAIGHTON", Command.STRAIGHTON, None), ("STRAIGHT ON", Command.STRAIGHTON, None),
    ("straight_on", Command.STRAIGHTON, None), (" Go-Back ", Command.GOBACK, None), ("left", Command.LEFT, None),
    ("C:LEFT", Command.LEFT, "C"), ("node-7: stop", Command.STOP, "node-7"), ("RIGHT", Command.RIGHT, None),
])
def test_commands_and_ids(text, command, sign_id):
    p = parse_payload(text)
    assert p is not None and p.command == command and p.sign_id == sign_id


@pytest.mark.parametrize("text", ["", "NOSIGNAL", "hello", "12345", "LEFTT", "LEFT\x00", "LE\nFT", "X" * 65,
                                  "A:B:LEFT", "bad id!:LEFT", ":LEFT", None, 42, "http://example.com/LEFT"])
def test_anything_else_is_not_a_command(text):
    assert parse_payload(text) is None


def test_canonical_text():
    assert parse_payload("c : straight on").text == "c:STRAIGHTON"


@pytest.mark.parametrize("text", ["R\u0131GHT", "\u017fTOP", "LEFT\u0085", "\u0085LEFT", "\uff33\uff34\uff2f\uff30",
                                  "GO\u00a0BACK", "STRAIGHT\u2028ON", "\u212aLEFT"])
def test_only_ascii_is_a_command(text):
    """Unicode case folding maps dotless i and long s onto ASCII, and NEL and NBSP are whitespace to Python:
    a printed sign holds ASCII, so nothing else may fold into a command."""
    assert parse_payload(text) is None
