"""Moving the palm camera straight above an object, for a closer look before the grasp.

The view itself is read by perception (``tabletop.top_view``, the tabletop
plugin's :func:`~groundling.plugins.perception.tabletop.behaviours.top_view_of`):
this module only puts the camera where that view is taken -- straight above
the object, ``height_m`` over the table, turned with the gripper's heading so
the arm's next move to the grasp is a short one -- and takes the frame. Where
the camera sits on the hand is measured from the first palm frame (its pose
in the base frame and the tool pose it was taken at), as the chess plugin's
palm camera does for the board; until then the hand itself goes over the
object, and the first frame only measures.

The module holds :class:`CloserLook`.
"""

from __future__ import annotations

import typing

import numpy as np

from groundling.robot.kinematics import IKError, top_down
from groundling.robot.transforms import quaternion_to_matrix

if typing.TYPE_CHECKING:
    from groundling.bus.sensors import RGBDFrame
    from groundling.robot.client import Arm

__all__ = ["CloserLook"]


class CloserLook:
    """``frame_over(xy, table_z, yaw) -> RGBDFrame | None``: a palm frame from straight above ``xy``.

    ``width`` x ``height`` is the palm frame asked for: at 0.18 m a 320 x 240
    view has about 0.8 mm pixels, which is plenty for a 3-6 cm toy.
    ``recentre_m``: an object found this far from where the camera was
    centred is worth a second look from straight above it (seen from the
    side, its sides show).
    """

    def __init__(
        self, arm: Arm, *, height_m: float = 0.18, width: int = 320, height: int = 240, speed: float = 0.6, timeout: float = 30.0, recentre_m: float = 0.01
    ) -> None:
        if not 0.10 <= height_m <= 0.40:
            raise ValueError(f"height_m must be 0.10..0.40 m above the table, got {height_m}")
        self.arm = arm
        self.height_m = height_m
        self.width, self.height = width, height
        self.speed = speed
        self.timeout = timeout
        self.recentre_m = recentre_m
        self.camera_offset: np.ndarray | None = None  # the camera's position in the tool frame, once measured

    def _pose_over(self, xy: np.ndarray, table_z: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """Tool position and orientation that put the camera ``height_m`` straight above ``xy``."""
        orientation = top_down(yaw)
        camera = np.array([xy[0], xy[1], table_z + self.height_m])
        offset = np.zeros(3) if self.camera_offset is None else self.camera_offset
        return camera - quaternion_to_matrix(orientation) @ offset, orientation

    def _frame(self) -> RGBDFrame | None:
        frame = self.arm.request_frame("palm", width=self.width, height=self.height, timeout=self.timeout)
        if self.camera_offset is None:
            self.camera_offset = (np.linalg.inv(self.arm.pose()) @ frame.T_base_camera)[:3, 3]
            return None  # measured; the caller moves again with it
        return frame

    def frame_over(self, xy: typing.Sequence[float], table_z: float, yaw: float) -> RGBDFrame | None:
        """Go with the palm camera above ``xy`` and take a frame; None when the arm cannot get there."""
        target = np.asarray(xy, dtype=float)[:2]
        for _ in range(2):
            for turn in (0.0, np.pi):  # the camera sees the same turned half a turn; the wrist may reach only one
                position, orientation = self._pose_over(target, table_z, yaw + turn)
                try:
                    self.arm.solve(position, orientation)
                    break
                except IKError:
                    continue
            else:
                return None
            if not self.arm.move_pose(position, orientation, speed=self.speed, timeout=self.timeout):
                return None
            frame = self._frame()
            if frame is not None:
                return frame
        return None
