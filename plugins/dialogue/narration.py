"""What the chess robot says: colloquial English for moves and game events.

A robot that announces "e2e4" sounds like a terminal; one that says "Pawn to
e4." or "I'll take your bishop with my knight." sounds like someone to play
with. These are pure functions from python-chess values to sentences, with no
I/O, so behaviours can hand the result to ``groundling_say`` and tests can
compare strings.

Wording varies among a few phrasings so that a game does not sound like a
machine reading a list, but the choice is a function of the position (its move
number), never of a random generator: the same game is always narrated the
same way.

This module holds :func:`describe_move` (the robot's moves in the first
person, the opponent's in the second), :func:`your_move`,
:func:`illegal_move`, :func:`intervention`, :func:`game_over` and
:func:`greeting`.
"""

from __future__ import annotations

import chess

SPEAKERS = ("robot", "opponent")


def piece_name(piece_type: chess.PieceType) -> str:
    """The spoken name of a piece type: ``knight``."""
    return chess.piece_name(piece_type)


def colour_name(colour: chess.Color) -> str:
    return "white" if colour == chess.WHITE else "black"


def _pick(board: chess.Board, phrasings: tuple[str, ...]) -> str:
    """One of ``phrasings``, chosen by the move number, so narration is varied yet repeatable.

    The move number, not the ply: each side's consecutive moves then cycle
    through all the phrasings, whichever colour the robot plays.
    """
    return phrasings[(board.ply() // 2) % len(phrasings)]


# -- moves -------------------------------------------------------------------------------------

_ROBOT = {
    "castle": ("I'll castle {side}.", "Castling {side}.", "I'm castling {side}."),
    "en_passant": ("Pawn takes pawn en passant on {to}.", "I'll take your pawn en passant on {to}.", "My pawn takes yours en passant, on {to}."),
    "promote_capture": ("I'll take your {victim} on {to} and promote my pawn to a {promo}.", "My pawn takes your {victim} on {to} and becomes a {promo}."),
    "promote": ("I'll promote my pawn on {to} to a {promo}.", "My pawn reaches {to}: it becomes a {promo}."),
    "capture": ("I'll take your {victim} with my {piece}.", "My {piece} takes your {victim} on {to}.", "{Piece} takes {victim} on {to}."),
    "move": ("{Piece} to {to}.", "I'll move my {piece} to {to}.", "My {piece} goes to {to}."),
}

_OPPONENT = {
    "castle": ("You castled {side}.", "You've castled {side}."),
    "en_passant": ("You took my pawn en passant on {to}.", "Your pawn takes mine en passant, on {to}."),
    "promote_capture": ("You took my {victim} on {to} and promoted your pawn to a {promo}.", "Your pawn takes my {victim} on {to} and becomes a {promo}."),
    "promote": ("You promoted your pawn on {to} to a {promo}.", "Your pawn reaches {to} and becomes a {promo}."),
    "capture": ("You took my {victim} with your {piece}.", "Your {piece} takes my {victim} on {to}."),
    "move": ("You moved your {piece} to {to}.", "Your {piece} goes to {to}.", "{Piece} to {to}, I see."),
}


def move_kind(board: chess.Board, move: chess.Move) -> str:
    """Which kind of sentence a move needs: castle, en_passant, promote(_capture), capture or move."""
    if board.is_castling(move):
        return "castle"
    if board.is_en_passant(move):
        return "en_passant"
    if move.promotion:
        return "promote_capture" if board.is_capture(move) else "promote"
    return "capture" if board.is_capture(move) else "move"


def check_suffix(board: chess.Board, move: chess.Move) -> str:
    """``" Checkmate!"``, ``" Check!"`` or nothing, for ``move`` played on ``board``."""
    if not board.gives_check(move):
        return ""
    after = board.copy(stack=False)
    after.push(move)
    return " Checkmate!" if after.is_checkmate() else " Check!"


def describe_move(board: chess.Board, move: chess.Move, *, speaker: str = "robot") -> str:
    """Say ``move`` in words; ``board`` is the position before it.

    ``speaker="robot"`` narrates the robot's own move in the first person
    ("I'll take your bishop with my knight."); ``speaker="opponent"`` tells
    the person what the robot saw them play ("You took my bishop with your
    knight.").
    """
    if speaker not in SPEAKERS:
        raise ValueError(f"speaker must be 'robot' or 'opponent', got {speaker!r}")
    if not board.is_legal(move):
        raise ValueError(f"{move.uci()} is not a legal move in {board.fen()!r}")
    kind = move_kind(board, move)
    piece = board.piece_type_at(move.from_square)
    assert piece is not None  # a legal move starts on a piece
    victim = chess.PAWN if kind == "en_passant" else board.piece_type_at(move.to_square)
    fields = {
        "piece": piece_name(piece),
        "Piece": piece_name(piece).capitalize(),
        "victim": piece_name(victim) if victim else "",
        "to": chess.square_name(move.to_square),
        "promo": piece_name(move.promotion) if move.promotion else "",
        "side": "kingside" if chess.square_file(move.to_square) > chess.square_file(move.from_square) else "queenside",
    }
    phrasings = (_ROBOT if speaker == "robot" else _OPPONENT)[kind]
    return _pick(board, phrasings).format(**fields) + check_suffix(board, move)


# -- the game around the moves -------------------------------------------------------------------


def your_move() -> str:
    return "Your move."


def illegal_move(seen: str) -> str:
    """Tell the person that what the robot saw on the board is not a legal move, and what to do about it."""
    return f"That move isn't legal: {_clause(seen)}. Please put the pieces back."


def intervention(request: str) -> str:
    """Ask a person for a hand, e.g. ``intervention("The knight on g1 fell over.")``."""
    return f"Could you help me? {_sentence(request)}"


def greeting(robot_colour: chess.Color) -> str:
    """Open the game: say who plays which colour and who moves first."""
    if robot_colour == chess.WHITE:
        return "Hello! Let's play chess. I have white, so I'll move first."
    return "Hello! Let's play chess. You have white, so you move first."


_DRAWS = {
    chess.Termination.INSUFFICIENT_MATERIAL: "Neither of us has enough pieces left to checkmate. It's a draw.",
    chess.Termination.FIFTY_MOVES: "Fifty moves without a capture or a pawn move. It's a draw.",
    chess.Termination.SEVENTYFIVE_MOVES: "Seventy-five moves without a capture or a pawn move. It's a draw.",
    chess.Termination.THREEFOLD_REPETITION: "The same position has come up three times. It's a draw.",
    chess.Termination.FIVEFOLD_REPETITION: "The same position has come up five times. It's a draw.",
}


def game_over(board: chess.Board, robot_colour: chess.Color | None = None) -> str:
    """Say why the game on ``board`` ended and who won.

    With ``robot_colour`` the robot speaks for itself ("Checkmate! I win.");
    without it, it names the colours ("Checkmate! White wins."). Draws that a
    player may claim (threefold repetition, fifty moves) count as ended.
    Raises ``ValueError`` when the game is still going.
    """
    outcome = board.outcome(claim_draw=True)
    if outcome is None:
        raise ValueError(f"the game in {board.fen()!r} is not over")
    if outcome.termination == chess.Termination.CHECKMATE and outcome.winner is not None:
        if robot_colour is None:
            return f"Checkmate! {colour_name(outcome.winner).capitalize()} wins."
        if outcome.winner == robot_colour:
            return "Checkmate! I win. Thank you for the game."
        return "Checkmate! You win. Well played!"
    if outcome.termination == chess.Termination.STALEMATE:
        return _stalemate(board.turn, robot_colour)
    return _DRAWS.get(outcome.termination, "The game is over. It's a draw.")


def _stalemate(stuck: chess.Color, robot_colour: chess.Color | None) -> str:
    if robot_colour is None:
        who = f"{colour_name(stuck).capitalize()} has no legal move and isn't"
    elif stuck == robot_colour:
        who = "I have no legal move and I'm not"
    else:
        who = "You have no legal move and you're not"
    return f"Stalemate! {who} in check. It's a draw."


def _clause(text: str) -> str:
    """``text`` without trailing punctuation, to sit inside a sentence."""
    return text.strip().rstrip(".!?;:").strip() or "something I couldn't make out"


def _sentence(text: str) -> str:
    """``text`` as a sentence: capitalised and ending in punctuation."""
    text = text.strip()
    if not text:
        return "Something went wrong."
    text = text[0].upper() + text[1:]
    return text if text[-1] in ".!?" else text + "."
