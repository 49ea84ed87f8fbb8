"""What the camera node publishes on `command`: consensus over frames, then the original's debounce.

- ``FrameConsensus``: a command is accepted only after ``frames`` consecutive
  frames read the same payload (removes the rare single-frame misreads).
- ``CommandDebouncer``: the same payload within ``repeat_window_s`` (15 s in
  the original) is not republished; a different one is published at once;
  NOSIGNAL when nothing is read, but never within ``nosignal_hold_s`` of a sign
  (a NOSIGNAL must not overwrite a sign read a moment earlier on the way in).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..payload import NOSIGNAL, parse_payload
from ..settings import Settings, param


@dataclass(frozen=True)
class DebounceConfig(Settings):
    repeat_window_s: float = param(15.0, "the same payload is not republished within this (the original's 15 s)",
                                   unit="s", lo=0.0, hi=3600.0, live=True)
    nosignal_hold_s: float = param(3.0, "no NOSIGNAL within this of a sign read", unit="s", lo=0.0, hi=3600.0,
                                   live=True)
    consensus_frames: int = param(2, "consecutive frames that must agree on a payload", lo=1, hi=100, live=True)


class FrameConsensus:
    def __init__(self, frames: int):
        self.frames = frames
        self._last: str | None = None
        self._count = 0

    def push(self, payload: str | None) -> str | None:
        """Feed one frame's canonical payload (or None); returns it once it is agreed."""
        if payload is None or payload != self._last:
            self._last, self._count = payload, (0 if payload is None else 1)
        else:
            self._count += 1
        return payload if payload is not None and self._count >= self.frames else None


class CommandDebouncer:
    def __init__(self, config: DebounceConfig = DebounceConfig()):
        self.cfg = config
        self.consensus = FrameConsensus(config.consensus_frames)
        self._published: str | None = None
        self._published_at = -float("inf")
        self._last_sign_at = -float("inf")

    def step(self, t: float, payloads: list[str]) -> str | None:
        """One frame at time t with the decoded payloads; returns the text to publish, or None."""
        signs = [p for p in (parse_payload(x) for x in payloads) if p is not None]
        agreed = self.consensus.push(signs[0].text if len(signs) >= 1 else None)
        if agreed is not None:
            self._last_sign_at = t
            return self._emit(t, agreed)
        if signs:  # a sign is in view but not agreed yet: say nothing
            self._last_sign_at = t
            return None
        if t - self._last_sign_at < self.cfg.nosignal_hold_s:
            return None
        return self._emit(t, NOSIGNAL)

    def _emit(self, t: float, text: str) -> str | None:
        if text == self._published and t - self._published_at < self.cfg.repeat_window_s:
            return None
        self._published, self._published_at = text, t
        return text
