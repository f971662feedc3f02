"""The simulated arm's grippers: the Panda hand and a narrow-fingered chess gripper, and the URDF that mounts each.

The arm is pybullet_data's Panda; ``gripper`` in the simarm settings chooses
what is mounted on its flange:

* ``panda``: Franka's own hand, as pybullet_data ships it (80 mm stroke, fingers
  21 mm wide and 14-25 mm thick, a palm 208 x 63 mm).
* ``narrow``: a small parallel gripper of the kind chess robots use, ours: an
  aluminium body 100 x 40 x 40 mm and two straight fingers 72 mm long, 10 mm
  wide and 5 mm thick (rubber pads on the inner faces), 60 mm stroke, 20 N.
  The fingers are long so the body stays 65 mm above the grasp point and passes
  over the neighbours' heads while the fingers close low on a piece; its grasp
  point is where the Panda hand's is (105 mm from the hand's mounting frame),
  so the arm's kinematics are the same with either.

Both keep the Panda's joint and link names (``panda_hand``,
``panda_finger_joint1/2``, ``panda_grasptarget``), so the driver, the renderer
and the palm camera work the same with either. Each is described to the
learner by a :class:`~groundling.bus.descriptions.GripperInfo` (the collision
geometry the URDF gives), which the driver answers on ``arm/gripper``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pybullet_data

from groundling.bus.descriptions import GripperInfo

__all__ = ["GRIPPERS", "GripperSpec", "gripper_spec", "robot_urdf"]

PANDA_URDF = "franka_panda/panda.urdf"  # in pybullet_data
_REPLACED_LINKS = ("panda_hand", "panda_leftfinger", "panda_rightfinger")
_REPLACED_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")


@dataclasses.dataclass(frozen=True)
class GripperSpec:
    """A gripper the simulated arm can carry: its description for the learner and, unless it is the Panda hand, its URDF parts."""

    info: GripperInfo
    links_xml: str = ""  # the links and joints replacing the Panda hand's; empty: the Panda hand itself

    @property
    def jaw_travel_m(self) -> float:
        """How far each jaw moves from the centre (the finger joints' upper limit)."""
        return self.info.stroke_m / 2


PANDA = GripperSpec(
    GripperInfo(
        name="panda",
        stroke_m=0.08,
        max_force_n=70.0,
        tool_offset_m=0.105,
        palm_half_length_m=0.104,
        palm_half_width_m=0.0316,
        palm_above_m=0.039,
        finger_half_width_m=0.0105,
        finger_bands_m=[-0.0072, 0.0005, 0.0082, 0.0159, 0.0236, 0.0313],
        finger_thickness_m=[0.0160, 0.0178, 0.0195, 0.0212, 0.0229, 0.0247],
    )
)

# The narrow gripper in the hand's frame (z down the fingers, y the closing axis): body from z 0 to 0.040,
# fingers from 0.040 to 0.112, grasp point at 0.105 (7 mm above the fingertips, as on the Panda hand).
_BODY = (0.040, 0.100, 0.040)  # x (across the jaws), y (along them), z
_FINGER = (0.010, 0.005, 0.072)  # x (width), y (thickness), z (length)
_STROKE = 0.060


def _finger(name: str, side: float) -> str:
    """One straight finger link, its inner face on the jaw's plane, ``side`` +1 (left, +y) or -1 (right)."""
    w, t, length = _FINGER
    box = f'<origin xyz="0 {side * t / 2} {length / 2}"/><geometry><box size="{w} {t} {length}"/></geometry>'
    return f"""
  <link name="{name}">
    <inertial><origin xyz="0 {side * t / 2} {length / 2}"/><mass value="0.02"/><inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00001" iyz="0" izz="0.000001"/></inertial>
    <visual>{box}<material name="narrow_finger"><color rgba="0.25 0.25 0.27 1"/></material></visual>
    <collision>{box}</collision>
  </link>"""


def _finger_joint(name: str, child: str, side: float) -> str:
    return f"""
  <joint name="{name}" type="prismatic">
    <parent link="panda_hand"/><child link="{child}"/>
    <origin rpy="0 0 0" xyz="0 0 {_BODY[2]}"/><axis xyz="0 {side:g} 0"/>
    <limit effort="20" lower="0.0" upper="{_STROKE / 2}" velocity="0.2"/>
  </joint>"""


_BODY_BOX = f'<origin xyz="0 0 {_BODY[2] / 2}"/><geometry><box size="{_BODY[0]} {_BODY[1]} {_BODY[2]}"/></geometry>'
_NARROW_LINKS = f"""
<robot>
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0.02"/><mass value="0.35"/><inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0003"/></inertial>
    <visual>{_BODY_BOX}<material name="narrow_body"><color rgba="0.55 0.57 0.6 1"/></material></visual>
    <collision>{_BODY_BOX}</collision>
  </link>{_finger("panda_leftfinger", 1.0)}{_finger("panda_rightfinger", -1.0)}
  {_finger_joint("panda_finger_joint1", "panda_leftfinger", 1.0)}{_finger_joint("panda_finger_joint2", "panda_rightfinger", -1.0)}
</robot>
"""

_GRASP_Z = 0.105  # the grasp point below the hand frame (the Panda hand's panda_grasptarget)
NARROW = GripperSpec(
    GripperInfo(
        name="narrow",
        stroke_m=_STROKE,
        max_force_n=20.0,
        tool_offset_m=_GRASP_Z,
        palm_half_length_m=_BODY[1] / 2,
        palm_half_width_m=_BODY[0] / 2,
        palm_above_m=round(_GRASP_Z - _BODY[2], 6),
        finger_half_width_m=_FINGER[0] / 2,
        finger_bands_m=[round(_GRASP_Z - _BODY[2] - _FINGER[2], 6)],
        finger_thickness_m=[_FINGER[1]],
    ),
    _NARROW_LINKS,
)

GRIPPERS: dict[str, GripperSpec] = {"panda": PANDA, "narrow": NARROW}


def gripper_spec(name: str) -> GripperSpec:
    """The gripper called ``name``, or a ValueError naming the known ones."""
    try:
        return GRIPPERS[name]
    except KeyError:
        raise ValueError(f"unknown gripper {name!r}; expected one of: {', '.join(sorted(GRIPPERS))}") from None


def _panda_dir() -> Path:
    return Path(pybullet_data.getDataPath()) / "franka_panda"


def _mounted(links_xml: str) -> str:
    """pybullet_data's Panda URDF with its hand replaced by ``links_xml``'s links and joints, meshes by absolute path."""
    panda = _panda_dir()
    root = ET.parse(panda / "panda.urdf").getroot()  # pybullet_data's own file: trusted, local
    at = len(root)
    for element in list(root):
        if (element.tag == "link" and element.get("name") in _REPLACED_LINKS) or (element.tag == "joint" and element.get("name") in _REPLACED_JOINTS):
            at = min(at, list(root).index(element))
            root.remove(element)
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith("package://"):
            mesh.set("filename", str(panda / filename.removeprefix("package://")))
    for offset, element in enumerate(ET.fromstring(links_xml)):  # where the hand was: the joints keep pybullet's order
        root.insert(at + offset, element)
    return ET.tostring(root, encoding="unicode")


def robot_urdf(name: str = "panda") -> str:
    """The path of the URDF to load for the Panda carrying gripper ``name``.

    The Panda hand is pybullet_data's file itself (a path pybullet resolves
    from its data path); another gripper's URDF is written once into the
    temporary directory under a name that hashes its text, atomically, so
    concurrent drivers and renderers share it safely.
    """
    spec = gripper_spec(name)
    if not spec.links_xml:
        return PANDA_URDF
    text = _mounted(spec.links_xml)
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / "groundling-urdf"
    folder.mkdir(exist_ok=True)
    path = folder / f"panda-{name}-{digest}.urdf"
    if not path.exists():
        fd, partial = tempfile.mkstemp(dir=folder, suffix=".partial")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
            os.replace(partial, path)
        except BaseException:
            Path(partial).unlink(missing_ok=True)
            raise
    return str(path)
