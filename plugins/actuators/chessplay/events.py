"""What the game tells the people at the board over the bus (``event/chess``), besides saying it.

A person hears "Your move" or "Could you put my knight back on f3?"; a
simulated person (the world side's :mod:`~groundling.plugins.actuators.simarm.simhuman`)
or a referee script reads the same request as a :class:`ChessEvent`, with the
position in FEN so nothing has to be parsed out of English.
"""

from __future__ import annotations

import dataclasses
import time

from groundling.bus.codec import message

__all__ = ["CHESS_EVENT_KEY", "ChessEvent"]

CHESS_EVENT_KEY = "event/chess"

KINDS = ("turn", "intervention", "illegal", "game_over")


@message("chess_event", schema=1)
@dataclasses.dataclass
class ChessEvent:
    """``kind``: ``turn`` (the opponent is to move in ``fen``), ``intervention`` (please make the
    board look like ``placement``; ``text`` says what went wrong), ``illegal`` (the opponent's move
    was not legal: put the board back to ``placement``), ``game_over`` (``text`` says how)."""

    kind: str
    fen: str = ""
    placement: str = ""
    text: str = ""
    stamp: float = dataclasses.field(default_factory=time.time)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"chess event kind must be one of {', '.join(KINDS)}, not {self.kind!r}")
