"""Off-board slots: where captured pieces (the graveyard) and the spare pieces for promotions stand beside the board.

Coordinates are in squares, board frame. The graveyard is on the robot's
right (board +x, beyond the h-file): 30 slots on a 1.1-square grid with
columns at x = 5.3, 6.4, 7.5 and 8.6 squares and rows from y = -6.2 to 2.6
squares. They fill in the order the arm reaches them best: the first slots
are reachable and in the shoulder camera's view for every board pose within
8 cm and 25 degrees of the default one (the first 11 for 55 mm squares, the
first 22 for 45 mm ones); the last ones only for most poses. The spare
queen, rook, bishop and knight of each colour stand on the robot's left
beyond the a-file, White's at x = -5.3 squares, y = -4.0, -2.9, -1.8, -0.7
(queen, rook, bishop, knight), Black's at x = -6.4 squares, y = -5.1, -4.0,
-2.9, -1.8; all of them reachable and seen for every pose in that range.
x = 5.3 squares clears a border of up to 0.8 squares and the widest foot.
Slots stand on the table, ``surface_m`` (measured, about -14 mm) below the
playing surface.

A large board set near the robot brings the first slots close to its base,
where the arm cannot come straight down. :meth:`OffBoardSlots.reorder` takes
a reachability test (the manipulator's :meth:`~.manipulator.Manipulator.reaches`)
and fills the slots it passes first, in the order above; the game calls it
once the board is found. :meth:`OffBoardSlots.layout_index` says which slot of
the layout a graveyard index went to.
"""

from __future__ import annotations

import typing

import chess
import numpy as np

from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.chess.board import BoardEstimate

__all__ = ["GRAVEYARD_SLOTS", "OffBoardSlots", "graveyard_in_board", "spare_in_board"]

# Graveyard slots in squares (board frame), in the order they fill: the ones the arm reaches and the shoulder
# camera sees for every board pose within 8 cm and 25 degrees of the default come first (the first 11 for
# 55 mm squares, the first 22 for 45 mm ones), nearer the robot before farther.
_GRAVEYARD = (
    (6.4, -5.1),
    (7.5, -5.1),
    (5.3, -4.0),
    (6.4, -4.0),
    (7.5, -4.0),
    (5.3, -2.9),
    (6.4, -2.9),
    (5.3, -1.8),
    (6.4, -1.8),
    (5.3, -0.7),
    (5.3, 0.4),
    (5.3, -5.1),
    (7.5, -2.9),
    (7.5, -1.8),
    (6.4, -0.7),
    (5.3, -6.2),
    (6.4, -6.2),
    (8.6, -2.9),
    (7.5, -0.7),
    (6.4, 0.4),
    (5.3, 1.5),
    (8.6, -5.1),
    (8.6, -4.0),
    (8.6, -1.8),
    (8.6, -0.7),
    (7.5, 0.4),
    (6.4, 1.5),
    (5.3, 2.6),
    (7.5, -6.2),
    (8.6, -6.2),
)
GRAVEYARD_SLOTS = len(_GRAVEYARD)
_SPARE_ORDER = (chess.QUEEN, chess.ROOK, chess.BISHOP, chess.KNIGHT)
# Spare slots in squares (board frame), by colour, in _SPARE_ORDER: all reachable and seen for every board pose
# within 8 cm and 25 degrees of the default one, for squares up to 55 mm.
_SPARES = {chess.WHITE: ((-5.3, -4.0), (-5.3, -2.9), (-5.3, -1.8), (-5.3, -0.7)), chess.BLACK: ((-6.4, -5.1), (-6.4, -4.0), (-6.4, -2.9), (-6.4, -1.8))}


def graveyard_in_board(index: int, square_m: float) -> tuple[float, float]:
    """Board-frame ``(x, y)`` of graveyard slot ``index`` (0..29) for squares of ``square_m``."""
    if not 0 <= int(index) < GRAVEYARD_SLOTS:
        raise ValueError(f"graveyard slots are 0..{GRAVEYARD_SLOTS - 1}, not {index!r}")
    x, y = _GRAVEYARD[int(index)]
    return x * square_m, y * square_m


def spare_in_board(colour: chess.Color, piece_type: int, square_m: float) -> tuple[float, float]:
    """Board-frame ``(x, y)`` of the spare ``piece_type`` (queen, rook, bishop or knight) of ``colour``."""
    if piece_type not in _SPARE_ORDER:
        raise ValueError(
            f"spares are queens, rooks, bishops and knights, not {chess.piece_name(piece_type) if piece_type in chess.PIECE_TYPES else piece_type!r}"
        )
    x, y = _SPARES[bool(colour)][_SPARE_ORDER.index(piece_type)]
    return x * square_m, y * square_m


class OffBoardSlots:
    """Where captured pieces and spare pieces stand beside the board, in the base frame (pure geometry).

    ``surface_m`` is the table's height relative to the playing surface
    (negative: the board's top is above the table); :meth:`from_frame`
    measures it from depth. See the module docstring for the layout.
    """

    def __init__(self, estimate: BoardEstimate, *, surface_m: float = -0.014) -> None:
        if not estimate.found:
            raise ValueError(f"off-board slots need a located board, not {estimate.status} ({estimate.reason})")
        self.estimate = estimate
        self.surface_m = float(surface_m)
        self.order: tuple[int, ...] = tuple(range(GRAVEYARD_SLOTS))  # graveyard index -> layout slot

    @classmethod
    def from_frame(cls, frame: RGBDFrame, estimate: BoardEstimate) -> OffBoardSlots:
        """Slots with the table height measured beside the board in a shoulder depth frame (the default if unseen)."""
        s = estimate.square_m
        local = estimate.to_board(frame.point_cloud(stride=2))
        beside = (np.abs(local[:, 0]) > 5.0 * s) & (np.abs(local[:, 0]) < 8.0 * s) & (np.abs(local[:, 1]) < 3.0 * s)
        low = beside & (local[:, 2] < 0.0) & (local[:, 2] > -0.05)
        if low.sum() < 200:
            return cls(estimate)
        return cls(estimate, surface_m=float(np.median(local[low, 2])))

    def _base(self, x: float, y: float) -> np.ndarray:
        return self.estimate.to_base(np.array([[x, y, self.surface_m]]))[0]

    def reorder(self, reachable: typing.Callable[[np.ndarray], bool]) -> list[int]:
        """Fill the layout slots ``reachable`` accepts (base-frame xyz) first, keeping the layout's order; the rest last.

        Returns the layout slots it refused (they are still used, last, if a
        game captures that many pieces).
        """
        base = [self._base(*graveyard_in_board(i, self.estimate.square_m)) for i in range(GRAVEYARD_SLOTS)]
        ok = [bool(reachable(base[i])) for i in range(GRAVEYARD_SLOTS)]
        self.order = tuple([i for i in range(GRAVEYARD_SLOTS) if ok[i]] + [i for i in range(GRAVEYARD_SLOTS) if not ok[i]])
        return [i for i in range(GRAVEYARD_SLOTS) if not ok[i]]

    def layout_index(self, i: int) -> int:
        """The layout slot (0..29, the module's order) that graveyard index ``i`` fills."""
        if not 0 <= int(i) < GRAVEYARD_SLOTS:
            raise ValueError(f"graveyard slots are 0..{GRAVEYARD_SLOTS - 1}, not {i!r}")
        return self.order[int(i)]

    def graveyard(self, i: int) -> np.ndarray:
        """Base-frame xyz (on the table) of graveyard index ``i`` (0..29): layout slot :meth:`layout_index`."""
        return self._base(*graveyard_in_board(self.layout_index(i), self.estimate.square_m))

    def spare(self, colour: chess.Color, piece_type: int) -> np.ndarray:
        """Base-frame xyz (on the table) of the spare ``piece_type`` of ``colour``."""
        return self._base(*spare_in_board(colour, piece_type, self.estimate.square_m))

    def all_slots(self) -> list[np.ndarray]:
        """Every graveyard slot, then every spare slot (White's, then Black's), base frame."""
        spares = [self.spare(c, t) for c in (chess.WHITE, chess.BLACK) for t in _SPARE_ORDER]
        return [self.graveyard(i) for i in range(GRAVEYARD_SLOTS)] + spares
