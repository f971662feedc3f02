"""What the driver and its renderer process say to each other (over a local pipe, in our codec).

Rendering a 640x480 frame on pybullet's CPU renderer holds the interpreter
for about 0.13 s, which would stall the physics loop and the joint-state
stream; so the driver keeps a second process that owns a render-only copy of
the scene. Each request carries the state to draw (joint angles, object poses,
camera pose) and, when objects were added or removed, their specs.

The pipe is local, but a request is built from commands that came over the
network (a camera size, a rate), so both messages declare their fields' limits
(:mod:`groundling.bus.fields`) and the codec checks them on each side: a
width of 640.5 or a NaN pose is refused before it reaches pybullet.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.bus.codec import message
from groundling.bus.fields import limits

MAX_OBJECTS = 1024  # objects in the mirrored scene
MAX_ROBOT_JOINTS = 64  # every joint of the robot, fixed ones too
_NAME = limits(min_len=1, max_len=64)
_POSE = limits(min_len=16, max_len=16)  # T_base_camera, row-major


@message("simarm_render_request", schema=1)
@dataclasses.dataclass
class RenderRequest:
    seq: int = dataclasses.field(metadata=limits(min=0))
    stamp: float
    camera: str = dataclasses.field(metadata=_NAME)
    width: int = dataclasses.field(metadata=limits(min=16, max=1920))  # the driver's CameraSettings limits
    height: int = dataclasses.field(metadata=limits(min=16, max=1440))
    hfov_deg: float = dataclasses.field(metadata=limits(min=1.0, max=179.0))
    pose: list[float] = dataclasses.field(metadata=_POSE)
    with_depth: bool
    joints: list[float] = dataclasses.field(metadata=limits(max_len=MAX_ROBOT_JOINTS))  # pybullet joint order
    # object id -> [x, y, z, qx, qy, qz, qw]
    poses: dict[str, list[float]] = dataclasses.field(metadata=limits(max_len=MAX_OBJECTS))
    scene_version: int
    # all object specs, when scene_version changed
    specs: list[dict] | None = dataclasses.field(default=None, metadata=limits(max_len=MAX_OBJECTS))


@message("simarm_render_result", schema=1)
@dataclasses.dataclass
class RenderResult:
    seq: int
    stamp: float
    camera: str = dataclasses.field(metadata=_NAME)
    fx: float = dataclasses.field(metadata=limits(min=0.0, min_open=True))
    fy: float = dataclasses.field(metadata=limits(min=0.0, min_open=True))
    cx: float
    cy: float
    pose: list[float] = dataclasses.field(metadata=_POSE)
    rgb: np.ndarray = dataclasses.field(metadata=limits(dtypes=("uint8",), shape=((16, 1440), (16, 1920), 3)))
    depth: np.ndarray | None = dataclasses.field(metadata=limits(dtypes=("float32",), shape=((16, 1440), (16, 1920))))
    render_seconds: float = dataclasses.field(metadata=limits(min=0.0))
