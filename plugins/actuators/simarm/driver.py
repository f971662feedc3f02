"""The simulated arm driver: a Franka Panda in pybullet, served over the bus like real hardware.

The driver owns the physics. Each step of its fixed clock it applies the
learner's latest commands through :class:`~.controller.JointController`,
steps pybullet, and publishes what a real arm would report: joint states
(``sensor/joint_state``), camera frames (``sensor/camera/<name>/rgbd``,
rendered in a separate process so rendering never stalls the control loop)
and events (``event/arm``). It takes ``cmd/joint_targets`` (closed loop),
``cmd/trajectory`` (open loop), ``cmd/gripper`` and ``cmd/camera``, and
answers the world side on ``world/request``. Bad messages are counted and
dropped by the bus; they never reach the physics.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import logging
import queue
import threading
import time
import typing

import numpy as np
import pybullet

from groundling.bus.codec import MessageError, decode, encode, message
from groundling.bus.commands import ArmEvent, CameraRequest, GripperCommand, JointTargets, Trajectory
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.bus.session import Bus
from groundling.plugins.actuators.arm.kinematics import PANDA
from groundling.plugins.actuators.simarm import scene
from groundling.plugins.actuators.simarm.controller import ControllerLimits, JointController, Mode
from groundling.plugins.actuators.simarm.render_protocol import RenderRequest, RenderResult
from groundling.plugins.actuators.simarm.renderer import Renderer
from groundling.plugins.actuators.simarm.settings import ArmSettings, CameraSettings
from groundling.plugins.actuators.simarm.world import WORLD_KEY, World, WorldReply, WorldRequest

log = logging.getLogger("groundling.simarm")

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
HAND_LINK = "panda_hand"
HOME = PANDA.rest  # the ready pose; the arm starts there
# a small arm's accelerations (rad/s^2); velocities and torques come from the URDF
ACCELERATION = np.array([7.5, 3.75, 5.0, 6.25, 7.5, 10.0, 10.0])
FINGER_SPEED = 0.1       # m/s per jaw
FINGER_MAX = 0.04        # m per jaw
HOLD_MIN_WIDTH = 0.004   # closed on something rather than on each other
HOLD_EPSILON = 0.003     # a grasp holds while the jaws stay this close to where they stopped
STATUS_KEY = "arm/status"
SERVICE_PERIOD_S = 0.002  # how often the loop looks after the renderer and the world side


@message("arm_status", schema=1)
@dataclasses.dataclass
class ArmStatus:
    """The driver's health: clocks, rates, what it published and what it dropped."""

    sim_time: float
    wall_time: float
    steps: int
    real_time_factor: float
    joint_states: int
    frames: dict[str, int]
    render_seconds: float
    dropped: dict[str, int]


@dataclasses.dataclass
class _Camera:
    name: str
    settings: CameraSettings
    hfov_deg: float
    with_depth: bool
    next_due: float = 0.0
    pending_once: bool = False


class Driver:
    """Runs the simulation until ``stop`` is set. Construct, then call :meth:`run` (blocks)."""

    def __init__(self, bus: Bus, settings: ArmSettings, stop: threading.Event | None = None) -> None:
        self.bus = bus
        self.settings = settings
        self.stop = stop or threading.Event()
        self.ready = threading.Event()
        self.sim_time = 0.0
        self.steps = 0
        self._targets: tuple[JointTargets, float] | None = None
        self._trajectory: Trajectory | None = None
        self._gripper: GripperCommand | None = None
        self._lock = threading.Lock()
        self._world_queue: queue.Queue[tuple[WorldRequest, concurrent.futures.Future[WorldReply]]] = queue.Queue()
        self._cameras = {
            "shoulder": _Camera("shoulder", settings.shoulder, scene.SHOULDER_HFOV_DEG, True),
            "palm": _Camera("palm", settings.palm, scene.PALM_HFOV_DEG, False),
        }
        self._frame_seq = 0
        self._wall_start = time.monotonic()
        self._joint_states = 0
        self._frames_sent = {name: 0 for name in self._cameras}
        self._render_seconds = 0.0
        self._deadman_reported = False
        self._trajectory_id: str | None = None
        self._sent_version = -1
        self._sent_setpoint: np.ndarray | None = None
        self._sent_fingers: tuple[float, float] | None = None

    def status(self) -> ArmStatus:
        wall = time.monotonic() - self._wall_start
        return ArmStatus(self.sim_time, wall, self.steps, self.sim_time / wall if wall > 0 else 0.0, self._joint_states,
                         dict(self._frames_sent), self._render_seconds, dict(self.bus.dropped))

    # -- bus callbacks (zenoh threads): store, never touch pybullet ----------------

    def _on_targets(self, _key: str, msg: JointTargets) -> None:
        if msg.position.shape != (len(ARM_JOINTS),):
            raise MessageError("wrong-size", f"joint targets need {len(ARM_JOINTS)} values, got {msg.position.shape}")
        with self._lock:
            self._targets = (msg, time.monotonic())

    def _on_trajectory(self, _key: str, msg: Trajectory) -> None:
        if msg.positions.shape[1] != len(ARM_JOINTS):
            raise MessageError("wrong-size", f"trajectory waypoints need {len(ARM_JOINTS)} values")
        with self._lock:
            self._trajectory = msg

    def _on_gripper(self, _key: str, msg: GripperCommand) -> None:
        with self._lock:
            self._gripper = msg

    def _on_camera(self, _key: str, msg: CameraRequest) -> None:
        camera = self._cameras.get(msg.camera)
        if camera is None:
            raise MessageError("unknown-camera", f"no camera {msg.camera!r}; cameras: {', '.join(self._cameras)}")
        width = msg.width or camera.settings.width
        height = msg.height or camera.settings.height
        with self._lock:
            camera.settings = CameraSettings(width, height, msg.rate_hz if msg.rate_hz > 0 else camera.settings.rate_hz)
            camera.pending_once = camera.pending_once or msg.rate_hz == 0

    def _on_world(self, _key: str, payload: bytes) -> list[tuple[str, bytes]]:
        try:
            request = decode(payload, WorldRequest)
        except MessageError as exc:
            self.bus.drop(exc.kind, str(exc))
            return [(self.bus.key(WORLD_KEY), encode(WorldReply(False, error=f"malformed world request ({exc})")))]
        future: concurrent.futures.Future[WorldReply] = concurrent.futures.Future()
        self._world_queue.put((request, future))
        try:
            reply = future.result(timeout=10)
        except concurrent.futures.TimeoutError:
            reply = WorldReply(False, error="the simulation did not answer in time")
        return [(self.bus.key(WORLD_KEY), encode(reply))]

    # -- simulation ------------------------------------------------------------

    def _setup(self) -> None:
        s = self.settings
        self.client = scene.connect(gui=s.gui)
        pybullet.setTimeStep(1.0 / s.physics_hz, physicsClientId=self.client)
        scene.build_static(self.client)
        self.robot = scene.build_robot(self.client)
        names = {pybullet.getJointInfo(self.robot, j, physicsClientId=self.client)[1].decode(): j
                 for j in range(pybullet.getNumJoints(self.robot, physicsClientId=self.client))}
        links = {pybullet.getJointInfo(self.robot, j, physicsClientId=self.client)[12].decode(): j for j in names.values()}
        self.arm_ids = [names[n] for n in ARM_JOINTS]
        self.finger_ids = [names[n] for n in FINGER_JOINTS]
        self.hand_link = links[HAND_LINK]
        info = [pybullet.getJointInfo(self.robot, j, physicsClientId=self.client) for j in self.arm_ids]
        self.max_force = np.array([i[10] for i in info])
        limits = ControllerLimits(np.array([i[8] for i in info]), np.array([i[9] for i in info]), np.array([i[11] for i in info]), ACCELERATION)
        for j, q in zip(self.arm_ids, HOME):
            pybullet.resetJointState(self.robot, j, q, physicsClientId=self.client)
        for j in self.finger_ids:
            pybullet.resetJointState(self.robot, j, FINGER_MAX, physicsClientId=self.client)
            pybullet.changeDynamics(self.robot, j, lateralFriction=1.5, spinningFriction=0.003, physicsClientId=self.client)
        # The real Panda's jaws share one rack, so they always move symmetrically (the URDF's <mimic>, which
        # pybullet ignores). Without this coupling each jaw pushes with the same saturated force wherever it
        # is, and a held object slides along the closing axis with every sideways acceleration of the hand.
        gear = pybullet.createConstraint(self.robot, self.finger_ids[0], self.robot, self.finger_ids[1], pybullet.JOINT_GEAR,
                                         [1, 0, 0], [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        pybullet.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=self.client)
        self.controller = JointController(limits, HOME, self.settings.deadman_s)
        self.finger_target = FINGER_MAX
        self.finger_force = 40.0
        self.closing = False
        self.holding = False
        self._held_width = 0.0
        self._widths: collections.deque[tuple[float, float]] = collections.deque()
        self.world = World(self.client)
        self.renderer = Renderer(self.settings.seed)

    def _declare(self) -> None:
        bus = self.bus
        bus.subscribe_messages("cmd/joint_targets", JointTargets, self._on_targets)
        bus.subscribe_messages("cmd/trajectory", Trajectory, self._on_trajectory)
        bus.subscribe_messages("cmd/gripper", GripperCommand, self._on_gripper)
        bus.subscribe_messages("cmd/camera", CameraRequest, self._on_camera)
        bus.queryable(WORLD_KEY, self._on_world)
        bus.queryable(STATUS_KEY, lambda key, _p: [(key, encode(self.status()))])
        self._state_pub = bus.publisher("sensor/joint_state")
        self._frame_pubs = {name: bus.publisher(f"sensor/camera/{name}/rgbd") for name in self._cameras}

    def event(self, kind: str, detail: str = "", **data: typing.Any) -> None:
        self.bus.put("event/arm", encode(ArmEvent(self.sim_time, kind, detail, data)))

    def run(self) -> None:
        """Step the simulation until stopped."""
        self._setup()
        self._declare()
        dt = 1.0 / self.settings.physics_hz
        state_period = 1.0 / self.settings.joint_state_hz
        wall_start = self._wall_start = time.monotonic()
        next_state = wall_start
        next_service = wall_start
        self.ready.set()
        self.event("started", f"simulated Panda, {self.settings.physics_hz:g} Hz physics")
        log.info("simulated arm ready on %s (physics %g Hz, %s)", self.bus.key("sensor/joint_state"),
                 self.settings.physics_hz, "real time" if self.settings.realtime else "as fast as possible")
        try:
            while not self.stop.is_set():
                now = time.monotonic()
                self._apply_commands(now)
                setpoint = self.controller.step(dt, self.sim_time, now, lambda: self._measured()[0])
                if self.controller.mode is Mode.HOLDING and self._deadman_reported is False:
                    self._deadman_reported = True
                    self.event("deadman", f"no joint targets for {self.settings.deadman_s:g}s: holding position")
                self._actuate(setpoint)
                pybullet.stepSimulation(physicsClientId=self.client)
                self.sim_time += dt
                self.steps += 1
                if now >= next_state:
                    next_state = max(next_state + state_period, now - state_period)  # keep the rate, skip a backlog
                    self._publish_state()
                if now >= next_service:  # cameras and the world side need not be polled every physics step
                    next_service = now + SERVICE_PERIOD_S
                    self._cameras_step(now)
                    self._world_step()
                if self.settings.realtime:
                    lag = wall_start + self.sim_time - time.monotonic()
                    if lag > 0:
                        time.sleep(lag)
        finally:
            self.renderer.close()
            pybullet.disconnect(physicsClientId=self.client)

    def _measured(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        states = pybullet.getJointStates(self.robot, self.arm_ids, physicsClientId=self.client)
        return (np.array([s[0] for s in states]), np.array([s[1] for s in states]), np.array([s[3] for s in states]))

    def _apply_commands(self, now: float) -> None:
        with self._lock:
            targets, self._targets = self._targets, None
            trajectory, self._trajectory = self._trajectory, None
            gripper, self._gripper = self._gripper, None
        if targets is not None:
            msg, received = targets
            self.controller.stream_target(msg.position, received, msg.speed)
            self._deadman_reported = False
            if self.controller.clamped:
                self.event("limit", "joint targets clamped to the joint limits")
        if trajectory is not None:
            self.controller.start_trajectory(trajectory.times, trajectory.positions, self.sim_time)
            self._trajectory_id = trajectory.id
        if (self.controller.mode is Mode.IDLE and self._trajectory_id is not None
                and not self.controller.trajectory_running):
            self.event("trajectory_done", self._trajectory_id)
            self._trajectory_id = None
        if gripper is not None:
            self.finger_force = float(np.clip(gripper.force, 1.0, 70.0))
            self.closing = gripper.action == "close"
            self.finger_target = {"open": FINGER_MAX, "close": 0.0}.get(gripper.action, (gripper.width or 0.0) / 2)
            self.finger_target = float(np.clip(self.finger_target, 0.0, FINGER_MAX))

    def _actuate(self, setpoint: np.ndarray) -> None:
        """Hand changed setpoints to pybullet's motors (they keep their targets between steps)."""
        if self._sent_setpoint is None or not np.array_equal(setpoint, self._sent_setpoint):
            pybullet.setJointMotorControlArray(
                self.robot, self.arm_ids, pybullet.POSITION_CONTROL, targetPositions=setpoint.tolist(),
                forces=self.max_force.tolist(), positionGains=[0.3] * len(self.arm_ids), physicsClientId=self.client,
            )
            self._sent_setpoint = setpoint.copy()
        fingers = (self.finger_target, self.finger_force)
        if fingers != self._sent_fingers:
            for j in self.finger_ids:
                pybullet.setJointMotorControl2(self.robot, j, pybullet.POSITION_CONTROL, targetPosition=self.finger_target,
                                               force=self.finger_force, maxVelocity=FINGER_SPEED, physicsClientId=self.client)
            self._sent_fingers = fingers

    def _gripper_state(self) -> tuple[float, bool]:
        """Jaw opening, and whether the jaws are closed on something.

        As a real gripper knows it: told to close, yet stopped short of closed
        (the width has not changed by 0.5 mm over the last 0.1 s). Once held,
        the grasp stands while the width stays within HOLD_EPSILON of where the
        jaws last stopped, as Franka's grasp tolerance does: a piece that shifts
        in the jaws while the arm moves, or gives a little and stops the jaws
        again, is still held; one that slips out (the jaws run on) is not.
        """
        states = pybullet.getJointStates(self.robot, self.finger_ids, physicsClientId=self.client)
        width = float(sum(s[0] for s in states))
        self._widths.append((self.sim_time, width))
        while self._widths and self.sim_time - self._widths[0][0] > 0.1:
            self._widths.popleft()
        span = max(w for _, w in self._widths) - min(w for _, w in self._widths)
        settled = self.sim_time - self._widths[0][0] >= 0.05 and span < 5e-4
        if self.holding:
            holding = self.closing and width > HOLD_MIN_WIDTH and (settled or abs(width - self._held_width) < HOLD_EPSILON)
        else:
            holding = self.closing and width > HOLD_MIN_WIDTH and settled
        if holding and settled:
            self._held_width = width  # the jaws stopped again (a piece that gave a little): hold from there
        if holding != self.holding:
            self.holding = holding
            self.event("grasp" if holding else "released", f"gripper width {width * 1000:.1f} mm")
        return width, holding

    def _publish_state(self) -> None:
        position, velocity, effort = self._measured()
        width, holding = self._gripper_state()
        msg = JointState(self.sim_time, list(ARM_JOINTS), position, velocity, effort, width, holding, self.controller.mode.value)
        self._state_pub.put(encode(msg))
        self._joint_states += 1

    # -- cameras -----------------------------------------------------------------

    def _camera_pose(self, camera: str) -> np.ndarray:
        if camera == "shoulder":
            return scene.shoulder_pose()
        state = pybullet.getLinkState(self.robot, self.hand_link, computeForwardKinematics=True, physicsClientId=self.client)
        return scene.pose_matrix(state[4], state[5]) @ scene.PALM_OFFSET

    def _cameras_step(self, now: float) -> None:
        result = self.renderer.poll()
        if result is not None:
            self._publish_frame(result)
        if self.renderer.busy:
            return
        with self._lock:
            due = [c for c in self._cameras.values() if c.pending_once or (c.settings.rate_hz > 0 and now >= c.next_due)]
            if not due:
                return
            camera = min(due, key=lambda c: (not c.pending_once, c.next_due))
            camera.pending_once = False
            if camera.settings.rate_hz > 0:
                camera.next_due = max(camera.next_due + 1.0 / camera.settings.rate_hz, now)
            size = (camera.settings.width, camera.settings.height)
        self._frame_seq += 1
        version = self.world.version
        self.renderer.request(RenderRequest(
            seq=self._frame_seq, stamp=self.sim_time, camera=camera.name, width=size[0], height=size[1],
            hfov_deg=camera.hfov_deg, pose=self._camera_pose(camera.name).ravel().tolist(), with_depth=camera.with_depth,
            joints=self._all_joint_positions(), poses=self.world.poses(), scene_version=version,
            specs=[s.as_dict() for s in self.world.specs.values()] if version != self._sent_version else None,
        ))
        self._sent_version = version

    def _all_joint_positions(self) -> list[float]:
        """Every joint of the robot (arm, fixed and fingers), in pybullet's order, for the renderer's mirror."""
        count = pybullet.getNumJoints(self.robot, physicsClientId=self.client)
        return [s[0] for s in pybullet.getJointStates(self.robot, list(range(count)), physicsClientId=self.client)]

    def _publish_frame(self, result: RenderResult) -> None:
        frame = RGBDFrame(result.stamp, result.camera, result.rgb.shape[1], result.rgb.shape[0], result.fx, result.fy,
                          result.cx, result.cy, result.pose, result.rgb, result.depth, result.seq, f"{result.camera}_optical")
        self._frame_pubs[result.camera].put(encode(frame))
        self._frames_sent[result.camera] += 1
        self._render_seconds = result.render_seconds

    # -- world -------------------------------------------------------------------

    def _world_step(self) -> None:
        while True:
            try:
                request, future = self._world_queue.get_nowait()
            except queue.Empty:
                return
            future.set_result(self.world.handle(request))
