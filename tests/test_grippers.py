"""The arm's grippers: what the driver says of its gripper, what the URDF mounts, and the learner's model of it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet
import pytest

from groundling.bus.codec import MessageError, decode, encode
from groundling.bus.descriptions import GripperInfo
from groundling.plugins.actuators.chessplay.manipulation.hand import HandModel
from groundling.plugins.actuators.simarm import grippers, scene
from groundling.plugins.actuators.simarm.settings import ArmSettings


@pytest.mark.parametrize("name", sorted(grippers.GRIPPERS))
def test_a_gripper_description_travels_the_bus_unchanged(name: str) -> None:
    info = grippers.gripper_spec(name).info
    assert decode(encode(info), GripperInfo) == info


def _tampered(**changes: object) -> bytes:
    """The narrow gripper's description with fields changed behind the dataclass's back, as a peer could send it."""
    info = grippers.NARROW.info
    fake = dataclasses.replace(info)
    for field, value in changes.items():
        object.__setattr__(fake, field, value)
    return encode(fake)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"finger_thickness_m": [0.005, 0.005]}, "finger_thickness_m"),
        ({"finger_bands_m": [0.01]}, "finger_bands_m"),
        ({"stroke_m": float("nan")}, "stroke_m"),
        ({"stroke_m": 5.0}, "stroke_m"),
        ({"name": ""}, "name"),
    ],
)
def test_a_bad_gripper_description_is_refused_naming_its_field(changes: dict[str, object], field: str) -> None:
    with pytest.raises(MessageError) as refused:
        decode(_tampered(**changes), GripperInfo)
    assert refused.value.kind == "invalid-field"
    assert field in str(refused.value)


def test_an_unknown_gripper_is_refused_in_one_line_naming_the_known_ones() -> None:
    with pytest.raises(ValueError, match="unknown gripper 'robotiq'; expected one of: narrow, panda"):
        ArmSettings.from_mapping({"gripper": "robotiq"})


def _robot_geometry(name: str) -> dict[str, object]:
    client = scene.connect()
    try:
        robot = scene.build_robot(client, name)
        joints = [pybullet.getJointInfo(robot, j, physicsClientId=client) for j in range(pybullet.getNumJoints(robot, physicsClientId=client))]
        by_name = {j[1].decode(): j for j in joints}
        shapes = {j[12].decode(): pybullet.getCollisionShapeData(robot, j[0], physicsClientId=client) for j in joints}
        return {"names": [j[1].decode() for j in joints], "finger_upper": by_name["panda_finger_joint1"][9], "shapes": shapes}
    finally:
        pybullet.disconnect(client)


def test_the_narrow_gripper_mounts_where_the_panda_hand_was_with_the_stroke_it_describes() -> None:
    panda, narrow = _robot_geometry("panda"), _robot_geometry("narrow")
    assert narrow["names"] == panda["names"]  # the driver and the renderer's mirror index joints alike
    assert narrow["finger_upper"] == pytest.approx(grippers.NARROW.info.stroke_m / 2)
    finger = narrow["shapes"]["panda_leftfinger"]  # type: ignore[index]
    box = np.array(finger[0][3])  # the collision box's full extents
    info = grippers.NARROW.info
    assert box[0] == pytest.approx(2 * info.finger_half_width_m)
    assert box[1] == pytest.approx(info.finger_thickness_m[0])
    assert box[2] == pytest.approx(info.palm_above_m - info.finger_bands_m[0])  # from the palm down to the tips


def test_the_hand_model_is_built_from_the_description_not_assumed() -> None:
    panda, narrow = (HandModel.from_info(grippers.gripper_spec(n).info) for n in ("panda", "narrow"))
    assert narrow.stroke_m == pytest.approx(0.06) and panda.stroke_m == pytest.approx(0.08)
    # open 30 mm, the narrow fingers reach 20 mm from the centre (15 + 5 thick), the Panda's 31-40 mm
    assert np.abs(narrow.boxes(0.03)[1:, :2]).max() == pytest.approx(0.02)
    assert np.abs(panda.boxes(0.03)[1:, :2]).max() == pytest.approx(0.015 + 0.0247)


@pytest.mark.slow
def test_the_driver_describes_the_gripper_it_carries_and_opens_it_to_its_stroke() -> None:
    from groundling.plugins.actuators.simarm.session import SimSession

    with SimSession(seed=1, settings={"gripper": "narrow"}) as sim:
        info = sim.arm.gripper(timeout=10.0)
        assert info == grippers.NARROW.info
        assert sim.arm.open_gripper(timeout=10.0)
        assert sim.arm.state().gripper_width == pytest.approx(0.06, abs=0.002)
