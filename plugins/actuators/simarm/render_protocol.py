"""What the driver and its renderer process say to each other (over a local pipe, in our codec).

Rendering a 640x480 frame on pybullet's CPU renderer holds the interpreter
for about 0.13 s, which would stall the physics loop and the joint-state
stream; so the driver keeps a second process that owns a render-only copy of
the scene. Each request carries the state to draw (joint angles, object poses,
camera pose) and, when objects were added or removed, their specs.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from groundling.bus.codec import message


@message("simarm_render_request", schema=1)
@dataclasses.dataclass
class RenderRequest:
    seq: int
    stamp: float
    camera: str
    width: int
    height: int
    hfov_deg: float
    pose: list[float]                 # T_base_camera, row-major
    with_depth: bool
    joints: list[float]               # every robot joint, in pybullet joint order
    poses: dict[str, list[float]]     # object id -> [x, y, z, qx, qy, qz, qw]
    scene_version: int
    specs: list[dict] | None = None   # all object specs, when scene_version changed


@message("simarm_render_result", schema=1)
@dataclasses.dataclass
class RenderResult:
    seq: int
    stamp: float
    camera: str
    fx: float
    fy: float
    cx: float
    cy: float
    pose: list[float]
    rgb: np.ndarray
    depth: np.ndarray | None
    render_seconds: float
