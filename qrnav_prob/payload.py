"""The sign payload grammar.

    payload  := [ sign_id ":" ] command
    command  := STRAIGHTON | GOBACK | RIGHT | LEFT | STOP
    sign_id  := 1..16 of [A-Za-z0-9_-]

Commands are matched ignoring case, spaces, underscores and hyphens, so the
variants people print (``STRAIGHT ON``, ``straight_on``, ``Go-Back``) all read
as the command. Anything else (garbage, numbers, text over 64 characters,
control characters) is not a command and never reaches the navigator.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

from .headings import Command

MAX_PAYLOAD_CHARS = 64
_ID = re.compile(r"^[A-Za-z0-9_-]{1,16}$")
_SEPARATORS = re.compile(r"[\s_\-]+")
NOSIGNAL = "NOSIGNAL"


@dataclass(frozen=True)
class ParsedPayload:
    command: Command
    sign_id: str | None

    @property
    def text(self) -> str:
        """Canonical form: 'COMMAND' or 'ID:COMMAND'."""
        return self.command.value if self.sign_id is None else f"{self.sign_id}:{self.command.value}"


def parse_payload(text: object) -> ParsedPayload | None:
    """The command (and id) a payload carries, or None when it is not a sign."""
    if not isinstance(text, str) or not text or len(text) > MAX_PAYLOAD_CHARS:
        return None
    return _parse_text(text)


@functools.lru_cache(maxsize=1024)
def _parse_text(text: str) -> ParsedPayload | None:
    """Cached: a filter parses the same few payloads at camera rate."""
    if not text.isascii() or any(ord(ch) < 32 and ch not in " \t" or ord(ch) == 127 for ch in text):
        return None  # ASCII only, before case folding: 'R\u0131GHT' and '\u017fTOP' fold onto commands
    stripped = text.strip()
    sign_id = None
    if ":" in stripped:
        sign_id, _, stripped = stripped.partition(":")
        sign_id = sign_id.strip()
        if not _ID.match(sign_id):
            return None
    word = _SEPARATORS.sub("", stripped).upper()
    try:
        return ParsedPayload(Command(word), sign_id)
    except ValueError:
        return None
