"""How fast and how carefully pieces are moved (:class:`ManipulationSettings`), and where the arm parks (:data:`PARK`)."""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["PARK", "ManipulationSettings"]

# Out of the shoulder camera's view of the table (the board, the graveyard and the spares), for board poses
# within 8 cm and 25 degrees of the default one: the arm raised and swung to the robot's left, hand at about
# (0.07, 0.38, 0.68) m. Found by a search over joint space for the pose nearest (in time at the joint
# velocity limits) to the working poses over the board; about a third of the way to the client's TUCKED.
PARK = np.array([0.76, -0.55, 0.618, -1.703, -0.362, 1.388, 0.785])


@dataclasses.dataclass
class ManipulationSettings:
    """How fast and how carefully pieces are moved. SI units; ``speed`` is a joint speed in rad/s.

    ``speed`` and ``acceleration`` bound every joint (the Panda's limits are
    2.175-2.61 rad/s) on straight-line paths, ``joint_leg_acceleration`` on
    moves in joint space (to and from parking); ``travel_speed`` /
    ``approach_speed`` bound the grasp point's speed at the clearance height /
    going down to or up from a piece, ``cartesian_acceleration`` its
    acceleration there (gentle: faster, the arm's joints fall behind each
    other and a straight descent bends by a centimetre) and
    ``travel_acceleration`` at the clearance height;
    ``clearance_m`` is how far above the tallest piece the hand (or the piece
    it holds) travels; the fingers close at ``grip_force_n`` (light: 10 N
    holds the heaviest piece twenty times over, and a harder squeeze turns a
    piece whose sides are not quite opposed, a knight gripped obliquely, about
    the closing axis: at 20 N one tilted by 15 degrees in the jaws and was set
    down 8 mm off, at 10 N by under 3); a piece is let
    go with its foot ``release_height_m`` above the surface, and the hand
    backs off the first centimetre at ``release_speed``.

    Room for the hand: the jaws open ``open_margin_m`` each side of a piece to
    be grasped (``release_margin_m`` of a piece being let go), never wider
    than ``max_grasp_width_m`` (nor than the gripper's stroke less 5 mm); a closing axis is taken when the hand's model
    stays ``hand_margin_m`` clear of the neighbours' (which are themselves
    conservative: the convex hulls of what depth shows); when no grasp or
    place clears them so at any height, the last resort accepts
    ``tight_margin_m`` (negative: the hulls overlap the hand that much; they
    are 2-4 mm wider than the pieces' real feet, the sensor's noise and the
    hidden far side made round). A piece is held when
    the jaws stop at least ``min_held_width_m`` apart. Waypoints are
    ``step_m`` apart near the pieces, ``travel_step_m`` at the clearance
    height; at a corner the hand slows to ``corner_speed``; a stop counts as
    arrived within ``arrive_tolerance_m``; the jaws have ``settle_s`` (robot
    clock) to do what they are told, and nothing waits longer than
    ``wall_timeout_s`` of wall time. ``use_servo_yaw`` takes the visual
    servo's yaw instead of the chosen closing axis (off: the servo's yaw
    knows nothing of the neighbours). ``park_pose`` is where :meth:`~Manipulator.park` goes.
    """

    speed: float = 1.5
    acceleration: float = 2.0
    joint_leg_acceleration: float = 3.0
    travel_speed: float = 0.7
    approach_speed: float = 0.45
    cartesian_acceleration: float = 1.5
    travel_acceleration: float = 3.0
    clearance_m: float = 0.03
    release_height_m: float = 0.002
    max_grasp_width_m: float = 0.075
    open_margin_m: float = 0.0035
    release_margin_m: float = 0.002
    hand_margin_m: float = 0.0005
    grip_force_n: float = 10.0
    min_held_width_m: float = 0.005
    step_m: float = 0.01
    travel_step_m: float = 0.02
    corner_speed: float = 0.12
    release_speed: float = 0.1
    arrive_tolerance_m: float = 0.001
    settle_s: float = 1.5
    use_servo_yaw: bool = False
    park_pose: tuple[float, ...] = tuple(float(x) for x in PARK)
    wall_timeout_s: float = 60.0
    tight_margin_m: float = -0.002

    def __post_init__(self) -> None:
        if not 0.05 <= self.speed <= 2.6:
            raise ValueError(f"speed must be 0.05..2.6 rad/s, got {self.speed!r}")
        for name in ("acceleration", "travel_speed", "approach_speed", "cartesian_acceleration", "step_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if not 0.02 <= self.max_grasp_width_m <= 0.08:
            raise ValueError("max_grasp_width_m must be 0.02..0.08 m (the Panda opens 80 mm)")
        if self.clearance_m < 0 or self.release_height_m < 0:
            raise ValueError("clearance_m and release_height_m must be >= 0")
