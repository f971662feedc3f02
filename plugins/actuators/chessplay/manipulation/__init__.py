"""Picking and placing chess pieces with a parallel-jaw gripper, from what the robot has perceived.

:class:`Manipulator` turns "move the piece standing at this point to that
point" into arm motions, through the learner's
:class:`~groundling.robot.client.Arm` only. It knows the board from a
:class:`~groundling.plugins.perception.chess.board.BoardEstimate`
(:meth:`~Manipulator.set_board`), the pieces' heights from a
:class:`~groundling.plugins.perception.chess.heights.HeightTable`, and what
stands around a piece from the shoulder camera's depth (:class:`ObstacleMap`,
refreshed by :meth:`Manipulator.observe` from a frame taken with the arm
parked, and kept up to date for the pieces the robot moves itself). It never
reads the simulator.

One module per idea:

* :mod:`.workspace`: the frames and heights conventions, and what the parts share;
* :mod:`.hand`: the gripper's model (:class:`HandModel`, from what the arm says of its gripper) and its clearance to the neighbours (:func:`hand_clearance`);
* :mod:`.obstacles`: the neighbours, from depth (:class:`ObstacleMap`, :class:`Obstacle`);
* :mod:`.slots`: the graveyard and the spares beside the board (:class:`OffBoardSlots`);
* :mod:`.grasps`: the closing axis, opening and grasp height (the grasp search);
* :mod:`.paths`: straight lines and joint-space legs for the hand;
* :mod:`.timing`: the trajectory's time law;
* :mod:`.execution`: sending legs and gripper commands through the Arm client and waiting for them;
* :mod:`.settings` and :mod:`.outcomes`: :class:`ManipulationSettings`, :data:`PARK`, :class:`ManipulationOutcome` (:data:`CAUSES`);
* :mod:`.manipulator`: the :class:`Manipulator` facade.

Example::

    manipulator = Manipulator(arm, measure_heights(frame, estimate, chess.Board()))
    manipulator.set_board(estimate)
    manipulator.observe(frame)                  # what stands where (depth), for choosing grasps
    outcome = manipulator.transfer(estimate.square_centre("e2"), estimate.square_centre("e4"), chess.PAWN)
    manipulator.park()
"""

from groundling.plugins.actuators.chessplay.manipulation.hand import HandModel, hand_clearance
from groundling.plugins.actuators.chessplay.manipulation.manipulator import Manipulator
from groundling.plugins.actuators.chessplay.manipulation.obstacles import Obstacle, ObstacleMap
from groundling.plugins.actuators.chessplay.manipulation.outcomes import CAUSES, ManipulationFailure, ManipulationOutcome
from groundling.plugins.actuators.chessplay.manipulation.settings import PARK, ManipulationSettings
from groundling.plugins.actuators.chessplay.manipulation.slots import GRAVEYARD_SLOTS, OffBoardSlots, graveyard_in_board, spare_in_board
from groundling.plugins.perception.chess.heights import HeightTable

__all__ = [
    "CAUSES",
    "GRAVEYARD_SLOTS",
    "PARK",
    "HandModel",
    "HeightTable",
    "ManipulationFailure",
    "ManipulationOutcome",
    "ManipulationSettings",
    "Manipulator",
    "Obstacle",
    "ObstacleMap",
    "OffBoardSlots",
    "graveyard_in_board",
    "hand_clearance",
    "spare_in_board",
]
