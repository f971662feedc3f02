"""Chess narration: the robot describes moves and game ends in plain, varied, repeatable English."""

from __future__ import annotations

import chess
import pytest

from groundling.plugins.dialogue import narration
from groundling.plugins.dialogue.narration import (
    describe_move,
    game_over,
    greeting,
    illegal_move,
    intervention,
    your_move,
)

ITALIAN = "r1bqkb1r/pppp1ppp/2n2n2/1B2p3/4P3/5N2/PPPP1PPP/RNBQK2R w KQkq - 4 7"  # move 7: first phrasings
EN_PASSANT_BLACK = "rnbqkbnr/pppp1ppp/8/8/3Pp3/8/PPP1PPPP/RNBQKBNR b KQkq d3 0 1"


def say(fen: str, uci: str, speaker: str = "robot") -> str:
    return describe_move(chess.Board(fen), chess.Move.from_uci(uci), speaker=speaker)


def with_ply(fen: str, ply: int) -> str:
    """The same position at another point of the game: ply = 2 * (fullmove - 1) + (1 if black is to move)."""
    fields = fen.split()
    fields[5] = str(ply // 2 + 1)
    assert (ply % 2 == 1) == (fields[1] == "b")
    return " ".join(fields)


def test_quiet_moves_in_both_voices() -> None:
    start = chess.STARTING_FEN
    assert say(start, "g1f3") == "Knight to f3."
    assert say(start, "e2e4") == "Pawn to e4."
    assert say(start, "g1f3", "opponent") == "You moved your knight to f3."


def test_captures_name_both_pieces() -> None:
    assert say(ITALIAN, "b5c6") == "I'll take your knight with my bishop."
    assert say(ITALIAN, "b5c6", "opponent") == "You took my knight with your bishop."


def test_castling_both_sides() -> None:
    assert say(ITALIAN, "e1g1") == "I'll castle kingside."
    assert say(ITALIAN, "e1g1", "opponent") == "You castled kingside."
    queenside = "r3k2r/pppq1ppp/2npbn2/4p3/4P3/2NPBN2/PPPQ1PPP/R3K2R w KQkq - 0 1"
    assert "queenside" in say(queenside, "e1c1")
    assert say(queenside, "e1c1", "opponent") == "You castled queenside."


def test_en_passant() -> None:
    assert say(EN_PASSANT_BLACK, "e4d3") == "Pawn takes pawn en passant on d3."
    assert say(EN_PASSANT_BLACK, "e4d3", "opponent") == "You took my pawn en passant on d3."
    assert "en passant on d3" in say(EN_PASSANT_BLACK, "e4d3")


def test_promotion_with_and_without_capture() -> None:
    fen = "r3k3/1P6/8/8/8/8/8/4K3 w - - 0 1"
    assert say("7k/1P6/8/8/8/8/8/4K3 w - - 0 1", "b7b8q") == "I'll promote my pawn on b8 to a queen. Check!"
    assert say(fen, "b7a8n") == "I'll take your rook on a8 and promote my pawn to a knight."
    assert say(fen, "b7a8n", "opponent") == "You took my rook on a8 and promoted your pawn to a knight."
    assert say("4k3/8/8/8/8/8/6p1/4K3 b - - 0 1", "g2g1r", "opponent") == "You promoted your pawn on g1 to a rook. Check!"


def test_check_and_checkmate() -> None:
    assert say("4k3/8/8/8/8/8/8/R3K3 w - - 0 1", "a1a8").endswith(" Check!")
    mate = say("6k1/5ppp/8/8/8/8/8/R5K1 w - - 0 1", "a1a8")
    assert mate == "Rook to a8. Checkmate!"
    assert say("6k1/5ppp/8/8/8/8/8/R5K1 w - - 0 1", "a1a8", "opponent") == "You moved your rook to a8. Checkmate!"


def test_wording_varies_with_the_ply_but_is_repeatable() -> None:
    fen = "4k3/8/8/8/8/8/8/4K1N1 w - - 0 1"
    said = [say(with_ply(fen, 2 * n), "g1f3") for n in range(3)]
    assert len(set(said)) == 3, said
    assert all("knight" in s.lower() and "f3" in s for s in said)
    assert said == [say(with_ply(fen, 2 * n), "g1f3") for n in range(3)]


def test_every_phrasing_fills_its_fields() -> None:
    positions = [
        (ITALIAN, "b5c6"),
        (ITALIAN, "e1g1"),
        (ITALIAN, "d2d3"),
        (EN_PASSANT_BLACK, "e4d3"),
        ("r3k3/1P6/8/8/8/8/8/4K3 w - - 0 1", "b7a8q"),
        ("7k/1P6/8/8/8/8/8/4K3 w - - 0 1", "b7b8q"),
    ]
    for fen, uci in positions:
        board = chess.Board(fen)
        for ply in range(board.ply() % 2, 12, 2):
            for speaker in narration.SPEAKERS:
                text = say(with_ply(fen, ply), uci, speaker)
                assert "{" not in text and "  " not in text and text[0].isupper() and text[-1] in ".!", text


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="not a legal move"):
        say(chess.STARTING_FEN, "e2e5")
    with pytest.raises(ValueError, match="speaker"):
        say(chess.STARTING_FEN, "e2e4", "referee")


def test_game_over_reasons() -> None:
    mated = chess.Board("R5k1/5ppp/8/8/8/8/8/6K1 b - - 0 1")
    assert game_over(mated) == "Checkmate! White wins."
    assert game_over(mated, chess.WHITE).startswith("Checkmate! I win.")
    assert game_over(mated, chess.BLACK) == "Checkmate! You win. Well played!"

    stalemate = chess.Board("k7/8/1Q6/8/8/8/8/7K b - - 0 1")
    assert game_over(stalemate) == "Stalemate! Black has no legal move and isn't in check. It's a draw."
    assert "You have no legal move" in game_over(stalemate, chess.WHITE)
    assert "I have no legal move" in game_over(stalemate, chess.BLACK)

    assert "enough pieces" in game_over(chess.Board("k7/8/8/8/8/8/8/6NK w - - 0 1"))
    assert "Fifty moves" in game_over(chess.Board("k7/8/8/8/8/8/8/R6K w - - 100 80"))

    board = chess.Board()
    for uci in ["g1f3", "g8f6", "f3g1", "f6g8"] * 2:
        board.push_uci(uci)
    assert "three times" in game_over(board)

    with pytest.raises(ValueError, match="not over"):
        game_over(chess.Board())


def test_the_other_sentences() -> None:
    assert your_move() == "Your move."
    assert illegal_move("the knight moved from g1 to g3.") == "That move isn't legal: the knight moved from g1 to g3. Please put the pieces back."
    assert intervention("the pawn on e4 fell over") == "Could you help me? The pawn on e4 fell over."
    assert "I'll move first" in greeting(chess.WHITE)
    assert "you move first" in greeting(chess.BLACK)
