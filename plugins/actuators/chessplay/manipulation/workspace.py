"""What the manipulator's parts share: the board's pose, the pieces' heights, what stands where, and the board frame's arithmetic.

Conventions, written down once. Positions are in the robot base frame (x
forward, y left, z up, metres). The board frame is the estimate's: origin at
the centre of the playing surface, x along the files (a -> h), y along the
ranks (1 -> 8), z up along the board's normal. At yaw 0 rank 1 is nearest the
robot and board +x points to the robot's right. Heights are along the
board's normal, relative to the board plane. A piece is given by the
base-frame point of its foot: ``(x, y)`` puts it on the board's surface;
``(x, y, z)`` on a surface at that height (the table beside the board is
about 14 mm below the playing surface).

One :class:`Workspace` is shared (not copied) by the grasp search, the path
planner and the facade, so a new board pose, height table or obstacle map is
seen by all of them at once.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from groundling.plugins.actuators.chessplay.manipulation.hand import HandModel
from groundling.plugins.actuators.chessplay.manipulation.obstacles import ObstacleMap
from groundling.plugins.actuators.chessplay.manipulation.outcomes import ManipulationFailure
from groundling.plugins.actuators.chessplay.manipulation.settings import ManipulationSettings
from groundling.plugins.perception.chess.board import BoardEstimate
from groundling.plugins.perception.chess.heights import HeightTable

__all__ = ["OFF_BOARD_SQUARES", "Workspace", "wrap"]

OFF_BOARD_SQUARES = 4.6  # a foot further than this from the board's centre (either axis) stands beside the board


def wrap(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclasses.dataclass
class Workspace:
    """The scene as the manipulator knows it; ``estimate`` and ``obstacles`` stay None until seen."""

    heights: HeightTable
    settings: ManipulationSettings
    hand: HandModel
    estimate: BoardEstimate | None = None
    obstacles: ObstacleMap | None = None

    def board(self) -> BoardEstimate:
        """The board's pose; a pick or place without one cannot be planned (``unreachable``)."""
        if self.estimate is None:
            raise ManipulationFailure("unreachable", "no board pose (call set_board first)")
        return self.estimate

    def to_board(self, point: np.ndarray) -> np.ndarray:
        """One base-frame point in the board frame."""
        return self.board().to_board(np.asarray(point, dtype=float)[None])[0]

    def to_base(self, point: npt.ArrayLike) -> np.ndarray:
        """One board-frame point in the base frame."""
        return self.board().to_base(np.asarray(point, dtype=float)[None])[0]

    def foot(self, point: npt.ArrayLike, surface: float | None = None) -> tuple[np.ndarray, float]:
        """The base-frame foot point and its surface height (board frame) for an xy or xyz given."""
        e = self.board()
        p = np.asarray(point, dtype=float).ravel()
        if p.shape not in ((2,), (3,)):
            raise ValueError(f"a position is (x, y) or (x, y, z) in metres, got shape {p.shape}")
        T = e.T_base_board
        R, t = T[:3, :3], T[:3, 3]
        if surface is None:
            surface = float(e.to_board(p[None])[0, 2]) if p.shape == (3,) else 0.0
        # board-frame (x, y) whose point at height `surface` has the base xy given
        b = p[:2] - t[:2] - R[:2, 2] * surface
        xy = np.linalg.solve(R[:2, :2], b)
        return e.to_base(np.array([[xy[0], xy[1], surface]]))[0], float(surface)

    def off_board(self, foot: np.ndarray) -> bool:
        """Whether a base-frame foot stands beside the board (a slot), where a place may move to where the hand fits."""
        return bool(np.any(np.abs(self.to_board(foot)[:2]) > OFF_BOARD_SQUARES * self.board().square_m))

    def board_yaw(self) -> float:
        R = self.board().T_base_board
        return math.atan2(R[1, 0], R[0, 0])

    def yaw_for(self, angle: float) -> float:
        """The tool yaw (base frame) that closes the jaws along ``angle`` (board frame)."""
        return self.board_yaw() + angle + math.pi / 2

    def lift_point(self, foot: np.ndarray, height: float) -> np.ndarray:
        """The point ``height`` above ``foot`` along the board's normal."""
        return foot + self.board().normal * height

    def travel_height(self, holding_offset: float | None) -> float:
        """Board-frame height of the grasp point when travelling (empty: ``None``; else the held piece's grasp offset).

        The fingertips (empty) or the held piece's foot (holding) pass
        ``clearance_m`` above the tallest piece, known or seen.
        """
        tallest = self.heights.tallest()
        if self.obstacles is not None:
            tallest = max(tallest, self.obstacles.tallest())
        low = holding_offset if holding_offset is not None else self.hand.fingertip_below_m
        return tallest + self.settings.clearance_m + low
