"""The driver's joint controller on its own clock: limits, smoothing, dead-man, trajectories."""

from __future__ import annotations

import numpy as np

from groundling.plugins.actuators.simarm.controller import ControllerLimits, JointController, Mode

LIMITS = ControllerLimits(lower=np.array([-1.0, -2.0]), upper=np.array([1.0, 2.0]), velocity=np.array([0.5, 1.0]), acceleration=np.array([2.0, 4.0]))
DT = 1.0 / 240


def _run(controller: JointController, seconds: float, wall: float = 0.0, t0: float = 0.0) -> list[np.ndarray]:
    out = []
    for k in range(int(seconds / DT)):
        out.append(controller.step(DT, t0 + k * DT, wall + k * DT, lambda: controller.setpoint).copy())
    return out


def test_velocity_and_acceleration_limits_shape_a_jump():
    c = JointController(LIMITS, np.zeros(2), deadman_s=100.0)  # the stream never stops here
    c.stream_target(np.array([0.8, -1.5]), now=0.0)
    path = np.array(_run(c, 4.0))
    speed = np.abs(np.diff(path, axis=0)) / DT
    assert np.all(speed <= LIMITS.velocity + 1e-9)
    assert np.all(np.abs(np.diff(speed, axis=0)) / DT <= LIMITS.acceleration * 1.01 + 1e-6)
    assert np.allclose(path[-1], [0.8, -1.5])


def test_speed_scales_the_velocity_limit():
    c = JointController(LIMITS, np.zeros(2), deadman_s=100.0)  # the stream never stops here
    c.stream_target(np.array([0.8, 0.0]), now=0.0, speed=0.25)
    path = np.array(_run(c, 1.0))
    assert np.max(np.abs(np.diff(path[:, 0])) / DT) <= 0.125 + 1e-9


def test_targets_are_clamped_to_the_joint_limits():
    c = JointController(LIMITS, np.zeros(2), deadman_s=100.0)  # the stream never stops here
    c.stream_target(np.array([5.0, -5.0]), now=0.0)
    assert c.clamped and np.allclose(c.target, [1.0, -2.0])


def test_dead_man_holds_the_measured_position_after_the_stream_stops():
    c = JointController(LIMITS, np.zeros(2), deadman_s=0.5)
    c.stream_target(np.array([0.8, 0.0]), now=0.0)
    _run(c, 0.4, wall=0.0)
    assert c.mode is Mode.STREAMING
    measured = np.array([0.15, 0.01])
    c.step(DT, 0.6, 0.6, lambda: measured)
    assert c.mode is Mode.HOLDING and np.allclose(c.setpoint, measured)
    _run(c, 1.0, wall=0.7)
    assert np.allclose(c.setpoint, measured)  # it does not carry on toward the old target


def test_trajectory_is_interpolated_on_the_simulated_clock():
    c = JointController(LIMITS, np.zeros(2), deadman_s=100.0)  # the stream never stops here
    c.start_trajectory(np.array([2.0, 4.0]), np.array([[0.4, 0.0], [0.4, 1.0]]), sim_now=10.0)
    assert c.mode is Mode.TRAJECTORY
    path = np.array(_run(c, 5.0, t0=10.0))
    halfway = path[int(1.0 / DT)]
    assert 0.1 < halfway[0] < 0.3  # on the way to the first waypoint
    assert c.mode is Mode.IDLE and not c.trajectory_running
    assert np.allclose(path[-1], [0.4, 1.0], atol=1e-6)
