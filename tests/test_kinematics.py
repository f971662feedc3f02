"""The Panda's numpy kinematics against the simulator's: same URDF, same frames, solvable targets solved.

The learner-side model is hardcoded from pybullet_data's franka_panda/panda.urdf;
these tests read that file and ask pybullet (DIRECT mode, no physics stepping)
where the links are, so a drift between the two shows up here first.
"""

from __future__ import annotations

import ast
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data
import pytest

from groundling.robot import kinematics, transforms
from groundling.robot.kinematics import (
    PANDA,
    IKError,
    forward,
    inverse,
    jacobian,
    link_frames,
    top_down,
)
from groundling.robot.transforms import (
    axis_angle_to_matrix,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_angle,
    rotation_vector,
    rpy_to_matrix,
)

URDF = Path(pybullet_data.getDataPath()) / "franka_panda" / "panda.urdf"


def _random_configurations(count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(PANDA.lower, PANDA.upper, (count, PANDA.dof))


class Sim:
    """A Panda loaded in a DIRECT pybullet client, posed by resetting joints and read back by link state."""

    def __init__(self) -> None:
        self.client = pybullet.connect(pybullet.DIRECT)
        self.robot = pybullet.loadURDF(str(URDF), useFixedBase=True, physicsClientId=self.client)
        infos = [
            pybullet.getJointInfo(self.robot, i, physicsClientId=self.client) for i in range(pybullet.getNumJoints(self.robot, physicsClientId=self.client))
        ]
        self.joint = {info[1].decode(): info[0] for info in infos}
        self.link = {info[12].decode(): info[0] for info in infos}

    def pose(self, q: np.ndarray, link: str = "panda_grasptarget") -> np.ndarray:
        for name, value in zip(PANDA.joint_names, q):
            pybullet.resetJointState(self.robot, self.joint[name], float(value), physicsClientId=self.client)
        state = pybullet.getLinkState(self.robot, self.link[link], computeForwardKinematics=True, physicsClientId=self.client)
        return transforms.homogeneous(quaternion_to_matrix(state[5]), state[4])  # the URDF link frame, not the COM


@pytest.fixture(scope="module")
def sim():
    sim = Sim()
    yield sim
    pybullet.disconnect(physicsClientId=sim.client)


# -- the model is the URDF --------------------------------------------------------


def test_the_model_is_the_urdf_the_simulator_loads():
    joints = {j.get("name"): j for j in ET.parse(URDF).getroot().iter("joint")}

    def origin(name: str) -> np.ndarray:
        o = joints[name].find("origin")
        xyz = [float(v) for v in o.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in o.get("rpy", "0 0 0").split()]
        return transforms.homogeneous(rpy_to_matrix(rpy), xyz)

    for i, name in enumerate(PANDA.joint_names):
        joint, limit = joints[name], joints[name].find("limit")
        assert joint.get("type") == "revolute"
        assert (PANDA.lower[i], PANDA.upper[i]) == (float(limit.get("lower")), float(limit.get("upper")))
        assert PANDA.max_velocity[i] == float(limit.get("velocity"))
        assert PANDA.max_effort[i] == float(limit.get("effort"))
        assert np.array_equal(PANDA.axes[i], [float(v) for v in joint.find("axis").get("xyz").split()])
        assert np.allclose(PANDA.origins[i], origin(name), atol=1e-15)
    assert joints["panda_joint1"].find("parent").get("link") == PANDA.base_link
    tool_chain = ["panda_joint8", "panda_hand_joint", "panda_grasptarget_hand"]
    assert [joints[j].get("type") for j in tool_chain] == ["fixed"] * 3
    assert joints[tool_chain[-1]].find("child").get("link") == PANDA.tool_link
    assert np.allclose(PANDA.tool, origin(tool_chain[0]) @ origin(tool_chain[1]) @ origin(tool_chain[2]), atol=1e-15)


def test_the_model_is_an_immutable_value():
    assert repr(PANDA) == "ArmModel(name='panda', dof=7, base_link='panda_link0', tool_link='panda_grasptarget')"
    assert PANDA == PANDA and hash(PANDA) == hash(PANDA)
    with pytest.raises(ValueError):
        PANDA.lower[0] = 0.0
    assert PANDA.within_limits(PANDA.rest) and PANDA.within_limits(PANDA.mid_range)
    assert not PANDA.within_limits(PANDA.upper + 0.01)


def test_the_learner_side_kinematics_never_imports_the_simulator():
    for module in (kinematics, transforms):
        tree = ast.parse(Path(module.__file__).read_text())
        imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        assert not any(name.split(".")[0] == "pybullet" for name in imported), module.__name__


# -- forward kinematics and the Jacobian ---------------------------------------------


def test_forward_matches_pybullet_on_random_configurations(sim):
    qs = _random_configurations(50, seed=1)
    ours = forward(PANDA, qs)  # one batched call
    frames = link_frames(PANDA, qs)
    position_errors, angle_errors = [], []
    for q, T, F in zip(qs, ours, frames):
        theirs = sim.pose(q)
        position_errors.append(np.linalg.norm(T[:3, 3] - theirs[:3, 3]))
        angle_errors.append(rotation_angle(T[:3, :3], theirs[:3, :3]))
        link7 = sim.pose(q, "panda_link7")
        assert np.allclose(F[-1], link7, atol=1e-6)
    assert max(position_errors) < 1e-6 and max(angle_errors) < 1e-6, (max(position_errors), max(angle_errors))
    assert np.allclose(forward(PANDA, qs[7]), ours[7], atol=1e-15)  # a single call agrees with the batch


def test_forward_at_the_ready_pose_is_a_grasp_from_above():
    T = forward(PANDA, PANDA.rest)
    assert np.allclose(T[:3, :3], quaternion_to_matrix(top_down(0.0)), atol=1e-9)
    assert np.allclose(T[:3, 3], [0.3069, 0.0, 0.4853], atol=1e-4)


def test_jacobian_matches_finite_differences_of_forward():
    h = 1e-6
    for q in _random_configurations(20, seed=2):
        steps = np.eye(PANDA.dof) * h
        plus, minus = forward(PANDA, q + steps), forward(PANDA, q - steps)  # (7, 4, 4) each
        linear = (plus[:, :3, 3] - minus[:, :3, 3]) / (2 * h)
        angular = rotation_vector(plus[:, :3, :3] @ np.swapaxes(minus[:, :3, :3], -1, -2)) / (2 * h)
        numeric = np.concatenate([linear, angular], axis=1).T
        assert np.allclose(jacobian(PANDA, q), numeric, atol=1e-6)


# -- inverse kinematics -------------------------------------------------------------


def _assert_reaches(q: np.ndarray, position, orientation=None, *, tol_m=1e-3, tol_rad=1e-2) -> None:
    assert q.shape == (7,) and PANDA.within_limits(q, tol=0.0)
    T = forward(PANDA, q)
    assert np.linalg.norm(T[:3, 3] - position) < tol_m
    if orientation is not None:
        assert rotation_angle(T[:3, :3], quaternion_to_matrix(orientation)) < tol_rad


def test_inverse_reaches_random_reachable_poses(sim):
    targets = forward(PANDA, _random_configurations(50, seed=3))
    for T in targets:
        position, orientation = T[:3, 3], matrix_to_quaternion(T[:3, :3])
        q = inverse(PANDA, position, orientation)
        _assert_reaches(q, position, orientation)
        assert np.allclose(sim.pose(q), T, atol=1e-3)  # and the simulator agrees


def test_inverse_places_the_tool_point_alone_near_the_seed():
    for q0 in _random_configurations(10, seed=4):
        position = forward(PANDA, q0)[:3, 3]
        seed = PANDA.clip(q0 + 0.2)
        q = inverse(PANDA, position, q_seed=seed)
        _assert_reaches(q, position)
        assert np.linalg.norm(q - seed) < 1.0  # the spare joints stay near the seed


@pytest.mark.parametrize("yaw", [0.0, np.pi / 2, -2.5])
def test_top_down_grasps_over_the_table(yaw):
    for x in (0.3, 0.5, 0.7):
        for y in (-0.3, 0.0, 0.3):
            for z in (0.02, 0.15, 0.3):
                q = inverse(PANDA, [x, y, z], top_down(yaw))
                _assert_reaches(q, [x, y, z], top_down(yaw))
                R = forward(PANDA, q)[:3, :3]
                assert np.allclose(R[:, 2], [0, 0, -1], atol=1e-2)  # pointing straight down
                assert np.allclose(R[:2, 0], [np.cos(yaw), np.sin(yaw)], atol=1e-2)  # heading yaw


def test_inverse_is_deterministic():
    T = forward(PANDA, _random_configurations(1, seed=5)[0])
    args = (PANDA, T[:3, 3], matrix_to_quaternion(T[:3, :3]))
    assert np.array_equal(inverse(*args), inverse(*args))
    assert np.array_equal(inverse(*args, q_seed=PANDA.mid_range), inverse(*args, q_seed=PANDA.mid_range))


@pytest.mark.parametrize("target, orientation", [([2.0, 0.0, 0.3], None), ([0.0, -1.5, 1.0], top_down(0.0))])
def test_an_out_of_reach_target_says_so(target, orientation):
    with pytest.raises(IKError, match=r"target \(.*\) is out of reach") as caught:
        inverse(PANDA, target, orientation)
    assert isinstance(caught.value, ValueError) and "\n" not in str(caught.value)


def test_an_unreachable_target_inside_the_reach_sphere_fails_cleanly():
    with pytest.raises(IKError, match="out of reach within the joint limits") as caught:
        inverse(PANDA, [0.0, 0.0, -0.6], restarts=4)  # under the base: only the joint limits forbid it
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(position=[0.5, 0.0]),
        dict(position=[0.5, 0.0, np.nan]),
        dict(position=[0.5, 0.0, 0.2], orientation=[0, 0, 0, 0]),
        dict(position=[0.5, 0.0, 0.2], q_seed=[0.0] * 6),
    ],
)
def test_malformed_arguments_are_value_errors_not_ik_failures(kwargs):
    with pytest.raises(ValueError) as caught:
        inverse(PANDA, **kwargs)
    assert not isinstance(caught.value, IKError)


# -- rotations ---------------------------------------------------------------------


def test_quaternions_and_matrices_round_trip_including_half_turns():
    rng = np.random.default_rng(6)
    quaternions = rng.normal(size=(200, 4))
    quaternions[:50, 3] = rng.normal(scale=1e-7, size=50)  # rotations within a hair of 180 degrees
    quaternions /= np.linalg.norm(quaternions, axis=1, keepdims=True)
    quaternions *= np.sign(quaternions[:, 3:])  # matrix_to_quaternion answers with w >= 0
    R = quaternion_to_matrix(quaternions)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12)
    assert np.allclose(matrix_to_quaternion(R), quaternions, atol=1e-9)
    assert np.allclose(axis_angle_to_matrix(*_axis_angle(rotation_vector(R))), R, atol=1e-9)


def test_rotation_vector_is_the_inverse_of_axis_angle():
    rng = np.random.default_rng(7)
    axes = rng.normal(size=(100, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, np.pi - 1e-6, 97), [0.0, 1e-9, np.pi / 2]])
    assert np.allclose(rotation_vector(axis_angle_to_matrix(axes, angles)), axes * angles[:, None], atol=1e-9)


def _axis_angle(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    angle = np.linalg.norm(v, axis=-1)
    return v / np.maximum(angle, 1e-300)[..., None], angle
