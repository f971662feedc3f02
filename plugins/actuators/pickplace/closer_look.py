"""Moving the palm camera straight above an object and reading its footprint there.

:mod:`groundling.plugins.perception.tabletop.top_view` says what a palm view
shows; this module puts the camera where that view is taken: straight above
the object, ``height_m`` over the table, turned with the gripper's heading so
the arm's next move to the grasp is a short one. Where the camera sits on the
hand is measured from the first palm frame (its pose in the base frame and
the tool pose it was taken at), as :class:`~groundling.plugins.perception.chess.palm_views.PalmCamera`
does for the chess board; until then the hand itself goes over the object.

The module holds :class:`CloserLook`.
"""

from __future__ import annotations

import typing

import numpy as np

from groundling.robot.kinematics import IKError, top_down
from groundling.robot.transforms import quaternion_to_matrix
from groundling.plugins.perception.tabletop.top_view import TopView, footprint_from_above

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["CloserLook", "outline_height"]


def outline_height(shape: str, table_z: float, top_z: float) -> float:
    """The height of a toy's widest section, which is its silhouette from above: a ball's middle, a prism's base, else its top."""
    if shape == "ball":
        return (table_z + top_z) / 2
    if shape == "triangle":
        return table_z
    return top_z


class CloserLook:
    """``look(xy, table_z, outline_z, yaw, extent, colour) -> TopView | None``: the palm camera's view of one object.

    ``outline_z`` is the height of the object's widest section (see
    :func:`~groundling.plugins.perception.tabletop.top_view.footprint_from_above`).

    ``width`` x ``height`` is the palm frame asked for: at 0.18 m a 320 x 240
    view has about 0.8 mm pixels, which is plenty for a 3-6 cm toy.
    """

    def __init__(self, arm: Arm, *, height_m: float = 0.18, width: int = 320, height: int = 240, speed: float = 0.6,
                 timeout: float = 30.0) -> None:
        if not 0.10 <= height_m <= 0.40:
            raise ValueError(f"height_m must be 0.10..0.40 m above the table, got {height_m}")
        self.arm = arm
        self.height_m = height_m
        self.width, self.height = width, height
        self.speed = speed
        self.timeout = timeout
        self.camera_offset: np.ndarray | None = None  # the camera's position in the tool frame, once measured
        self.recentre_m = 0.01  # an object found this far from where the camera was centred is looked at again

    def _pose_over(self, xy: np.ndarray, table_z: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """Tool position and orientation that put the camera ``height_m`` straight above ``xy``."""
        orientation = top_down(yaw)
        camera = np.array([xy[0], xy[1], table_z + self.height_m])
        offset = np.zeros(3) if self.camera_offset is None else self.camera_offset
        return camera - quaternion_to_matrix(orientation) @ offset, orientation

    def _frame(self) -> typing.Any:
        frame = self.arm.request_frame("palm", width=self.width, height=self.height, timeout=self.timeout)
        if self.camera_offset is None:
            self.camera_offset = (np.linalg.inv(self.arm.pose()) @ frame.T_base_camera)[:3, 3]
            return None  # measured; the caller moves again with it
        return frame

    def look(self, xy: typing.Sequence[float], table_z: float, outline_z: float, yaw: float, extent: typing.Sequence[float],
             colour: np.ndarray) -> TopView | None:
        """Go above the object and read it; None when the arm cannot get there or the view does not show it plainly."""
        xy = np.asarray(xy[:2], dtype=float)
        view = self._look_once(xy, table_z, outline_z, yaw, extent, colour)
        if view is not None and float(np.linalg.norm(view.xy - xy)) > self.recentre_m:
            # it was nudged since the shoulder saw it: seen from the side its sides show, so look again from above it
            again = self._look_once(view.xy, table_z, outline_z, view.yaw, extent, colour)
            view = again if again is not None else view
        return view

    def _look_once(self, xy: np.ndarray, table_z: float, outline_z: float, yaw: float, extent: typing.Sequence[float],
                   colour: np.ndarray) -> TopView | None:
        for _ in range(2):
            for turn in (0.0, np.pi):  # the camera sees the same turned half a turn; the wrist may reach only one
                position, orientation = self._pose_over(xy, table_z, yaw + turn)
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
                return footprint_from_above(frame, xy, extent, outline_z, colour)
        return None
