"""The simulated workcell, built the same way in the physics process and in the renderer.

The robot's base frame is the world frame: the Panda's ``panda_link0`` sits at
the origin on the table top (z = 0), x forward over the table, y left, z up.
Objects are described by :class:`ObjectSpec` (plain data, so the world side can
send them over the bus and the renderer can rebuild them); this module turns
specs into pybullet bodies.

Shapes: ``box`` (size: x, y, z), ``cylinder`` (radius, height) and ``sphere``
(radius) are centred on their position; ``mesh`` (size: one scale factor,
``mesh``: ``"<family>/<type>"`` of a chess piece from :mod:`.chess_meshes`, or
``"toys/<kind>"`` of a toy block from :mod:`.toy_meshes`) stands on its
position, which is the centre of the piece's foot.
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pybullet
import pybullet_data

from groundling.plugins.actuators.simarm import chess_meshes, grippers, toy_meshes

PANDA_URDF = grippers.PANDA_URDF
TABLE_TOP_Z = 0.0
TABLE_CENTRE = (0.45, 0.0)
TABLE_SIZE = (1.0, 1.2, 0.05)
TABLE_RGBA = (0.62, 0.50, 0.38, 1.0)
FLOOR_Z = -0.75
FLOOR_RGBA = (0.45, 0.46, 0.50, 1.0)
SHAPES = ("box", "cylinder", "sphere", "mesh")


def mesh_library(name: str) -> typing.Any:
    """The module that names, builds and caches a mesh: the toys' for ``toys/...``, the chess pieces' for the rest."""
    return toy_meshes if str(name).partition("/")[0] == toy_meshes.FAMILY else chess_meshes


@dataclasses.dataclass
class ObjectSpec:
    """A rigid object: shape and size in metres, colour as RGBA in 0..1, pose in the base frame."""

    id: str
    shape: str
    size: list[float]
    rgba: list[float] = dataclasses.field(default_factory=lambda: [0.8, 0.1, 0.1, 1.0])
    mass: float = 0.05
    position: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.0, 0.02])
    orientation: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0, 0.0, 1.0])
    friction: float = 1.0
    mesh: str = ""  # "<family>/<type>" for shape "mesh" (size is then [scale]); empty otherwise

    def __post_init__(self) -> None:
        expected = {"box": 3, "cylinder": 2, "sphere": 1, "mesh": 1}
        if self.shape not in expected:
            raise ValueError(f"shape must be one of {', '.join(SHAPES)}, not {self.shape!r}")
        if self.shape == "mesh":
            if len(self.size) != 1 or not (0.1 <= self.size[0] <= 10):
                raise ValueError(f"a mesh takes 1 size value (its scale, 0.1..10), got {self.size}")
            mesh_library(self.mesh).parse_name(self.mesh)
        elif self.mesh:
            raise ValueError(f"only shape 'mesh' takes a mesh name, not a {self.shape}")
        elif len(self.size) != expected[self.shape] or any(not (0 < s < 2) for s in self.size):
            raise ValueError(f"a {self.shape} takes {expected[self.shape]} size value(s) in metres, got {self.size}")
        if len(self.rgba) != 4 or len(self.position) != 3 or len(self.orientation) != 4:
            raise ValueError("rgba takes 4 values, position 3 and orientation a quaternion (x, y, z, w)")
        if self.mass < 0:
            raise ValueError("mass must be >= 0 (0 makes a fixed object)")

    def as_dict(self) -> dict[str, typing.Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: typing.Mapping[str, typing.Any]) -> ObjectSpec:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown object field(s): {', '.join(sorted(unknown))}")
        return cls(**data)


def connect(gui: bool = False) -> int:
    """A pybullet client with our search path and gravity."""
    client = pybullet.connect(pybullet.GUI if gui else pybullet.DIRECT)
    pybullet.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=client)
    pybullet.setGravity(0, 0, -9.81, physicsClientId=client)
    return client


def build_static(client: int) -> tuple[int, int]:
    """Floor and table; returns (floor, table) body ids.

    Both are plain coloured boxes: pybullet's CPU renderer spends its time per
    covered pixel, and the textured plane of pybullet_data costs about half
    as much again as the whole table.
    """
    floor_half = [3.0, 3.0, 0.01]
    floor = pybullet.createMultiBody(
        0,
        pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=floor_half, physicsClientId=client),
        pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=floor_half, rgbaColor=FLOOR_RGBA, physicsClientId=client),
        [0, 0, FLOOR_Z - floor_half[2]],
        physicsClientId=client,
    )
    half = [s / 2 for s in TABLE_SIZE]
    shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, physicsClientId=client)
    visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_RGBA, physicsClientId=client)
    table = pybullet.createMultiBody(0, shape, visual, [TABLE_CENTRE[0], TABLE_CENTRE[1], TABLE_TOP_Z - half[2]], physicsClientId=client)
    pybullet.changeDynamics(table, -1, lateralFriction=1.0, physicsClientId=client)
    return floor, table


def build_robot(client: int, gripper: str = "panda") -> int:
    """The Panda with its base at the origin, carrying ``gripper`` (see :mod:`.grippers`)."""
    flags = pybullet.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
    return pybullet.loadURDF(grippers.robot_urdf(gripper), [0, 0, 0], useFixedBase=True, flags=flags, physicsClientId=client)


def build_object(client: int, spec: ObjectSpec, *, static: bool = False) -> int:
    """A body for ``spec``; ``static`` bodies (the renderer's) have no mass."""
    if spec.shape == "box":
        kwargs: dict[str, typing.Any] = {"halfExtents": [s / 2 for s in spec.size]}
        geom = pybullet.GEOM_BOX
        shape = pybullet.createCollisionShape(geom, physicsClientId=client, **kwargs)
        visual = pybullet.createVisualShape(geom, rgbaColor=spec.rgba, physicsClientId=client, **kwargs)
    elif spec.shape == "cylinder":
        radius, height = spec.size
        shape = pybullet.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=client)
        visual = pybullet.createVisualShape(pybullet.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=spec.rgba, physicsClientId=client)
    elif spec.shape == "sphere":
        shape = pybullet.createCollisionShape(pybullet.GEOM_SPHERE, radius=spec.size[0], physicsClientId=client)
        visual = pybullet.createVisualShape(pybullet.GEOM_SPHERE, radius=spec.size[0], rgbaColor=spec.rgba, physicsClientId=client)
    else:
        # pybullet makes a convex hull of an OBJ's vertices for collision: the coarse file is plenty for that
        scale = [spec.size[0]] * 3
        library = mesh_library(spec.mesh)
        try:
            shape = pybullet.createCollisionShape(
                pybullet.GEOM_MESH, fileName=str(library.mesh_path(spec.mesh, collision=True)), meshScale=scale, physicsClientId=client
            )
            visual = pybullet.createVisualShape(
                pybullet.GEOM_MESH, fileName=str(library.mesh_path(spec.mesh)), meshScale=scale, rgbaColor=spec.rgba, physicsClientId=client
            )
        except (OSError, pybullet.error) as exc:
            raise ValueError(f"cannot load the mesh {spec.mesh}: {exc}") from None
    # A chess set puts 32 meshes at rest on the board: as plain rigid bodies (maximal coordinates) that may
    # fall asleep once settled they cost the physics clock a fraction of what awake multibodies do.
    mesh = spec.shape == "mesh"
    body = pybullet.createMultiBody(
        0.0 if static else spec.mass, shape, visual, spec.position, spec.orientation, useMaximalCoordinates=mesh, physicsClientId=client
    )
    if not static:
        extra = {"activationState": pybullet.ACTIVATION_STATE_ENABLE_SLEEPING} if mesh else {}
        pybullet.changeDynamics(body, -1, lateralFriction=spec.friction, spinningFriction=0.001, rollingFriction=0.0005, physicsClientId=client, **extra)
    return body


def look_at(eye: typing.Sequence[float], target: typing.Sequence[float], up: typing.Sequence[float] = (0, 0, 1)) -> np.ndarray:
    """T_base_camera for an optical frame (x right, y down, z forward) at ``eye`` looking at ``target``."""
    eye_v, target_v, up_v = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target_v - eye_v
    z /= np.linalg.norm(z)
    x = np.cross(z, up_v)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye_v
    return T


# The shoulder camera: on a mast just behind the base, looking down at the middle of the table
# from about 1.5 m (inside the PrimeSense range of 0.5-5 m).
SHOULDER_EYE = (-0.10, 0.0, 1.35)
SHOULDER_TARGET = (0.50, 0.0, 0.0)
SHOULDER_HFOV_DEG = 58.0
PALM_HFOV_DEG = 70.0
# the palm camera sits on the hand, looking along the gripper, offset from the jaws
PALM_OFFSET = np.array([[1.0, 0.0, 0.0, 0.05], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.04], [0.0, 0.0, 0.0, 1.0]])


def shoulder_pose() -> np.ndarray:
    return look_at(SHOULDER_EYE, SHOULDER_TARGET)


def pose_matrix(position: typing.Sequence[float], quaternion: typing.Sequence[float]) -> np.ndarray:
    """A 4x4 transform from a position and a pybullet (x, y, z, w) quaternion."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(pybullet.getMatrixFromQuaternion(quaternion)).reshape(3, 3)
    T[:3, 3] = position
    return T
