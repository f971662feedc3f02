"""Picking and placing chess pieces (being split by idea; the facade is :class:`Manipulator`)."""

from groundling.plugins.actuators.chessplay.manipulation.manipulator import *  # noqa: F403
from groundling.plugins.actuators.chessplay.manipulation.manipulator import HeightTable  # noqa: F401
