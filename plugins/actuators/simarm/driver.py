"""The simulated arm driver: a Franka Panda in pybullet, served over the bus like real hardware.

The driver owns the physics. Each step of its fixed clock it applies the
learner's latest commands through :class:`~.controller.JointController`,
steps pybullet, and publishes what a real arm would report: joint states
(``sensor/joint_state``), camera frames (``sensor/camera/<name>/rgbd``,
rendered in a separate process so rendering never stalls the control loop)
and events (``event/arm``). It takes ``cmd/joint_targets`` (closed loop),
``cmd/trajectory`` (open loop), ``cmd/gripper`` and ``cmd/camera``, and
answers the world side on ``world/request``.

No command can stop it. Commands arrive as raw bytes and pass
:mod:`~.admission` in the bus thread (decoded, every field the driver uses
checked, stale, future-dated and replayed stamps refused); a command that
fails is answered with an ``event/arm`` of kind ``refused`` naming the key and
the field (at most ``refusals_per_s`` such events a second, the rest counted)
and never reaches the physics. In the loop, each command is applied under a
guard: one that raises anyway is dropped, refused, and the arm holds where it
is. Each part of a step (commands, control, physics, joint states, cameras,
world side) has its own guard as well, so an unexpected error is logged once,
counted in :class:`ArmStatus` ``errors`` and the loop and the joint-state
stream go on. The renderer process is expendable: when it dies or hangs it is
replaced (``renderer_restarted``) and the frame it owed is asked for again.

The dead-man counts from the receipt of the last accepted joint-targets
message (wall monotonic time); its ``deadman`` event carries the measured
``since_last_s``, receipt to holding.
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
from groundling.bus.descriptions import GRIPPER_KEY
from groundling.bus.keys import suffix_of
from groundling.bus.sensors import JointState, RGBDFrame
from groundling.bus.session import Bus
from groundling.plugins.actuators.simarm import admission, grippers, scene
from groundling.plugins.actuators.simarm.admission import EventBudget, Freshness, Refusal
from groundling.plugins.actuators.simarm.controller import ControllerLimits, JointController, Mode
from groundling.plugins.actuators.simarm.render_protocol import RenderRequest, RenderResult
from groundling.plugins.actuators.simarm.renderer import RENDER_NICENESS, Renderer, RendererDied, RenderError
from groundling.plugins.actuators.simarm.settings import ArmSettings, CameraSettings
from groundling.plugins.actuators.simarm.world import WORLD_KEY, World, WorldReply, WorldRequest
from groundling.robot.kinematics import PANDA

log = logging.getLogger("groundling.simarm")

ARM_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("panda_finger_joint1", "panda_finger_joint2")
HAND_LINK = "panda_hand"
HOME = PANDA.rest  # the ready pose; the arm starts there
# a small arm's accelerations (rad/s^2); velocities and torques come from the URDF
ACCELERATION = np.array([7.5, 3.75, 5.0, 6.25, 7.5, 10.0, 10.0])
FINGER_SPEED = 0.1  # m/s per jaw
HOLD_MIN_WIDTH = 0.004  # closed on something rather than on each other
HOLD_EPSILON = 0.003  # a grasp holds while the jaws stay this close to where they stopped
STATUS_KEY = "arm/status"
SERVICE_PERIOD_S = 0.002  # how often the loop looks after the renderer and the world side
RESTART_BACKOFF_S = (0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0)  # after the 1st, 2nd ... death in a row without a frame

T = typing.TypeVar("T")


@message("arm_status", schema=2)
@dataclasses.dataclass
class ArmStatus:
    """The driver's health: clocks, rates, what it published, dropped and refused, and what went wrong.

    ``refused`` counts refused commands by kind (malformed, invalid-field,
    stale, future, replayed, error ...); ``errors`` counts unexpected
    exceptions by the part of the step they happened in (none in a healthy
    run); ``renderer_recovery_s`` is the last restart's time from detecting the
    renderer's death to its next frame. (The ``renderer_restarted`` event's
    ``down_s`` is detection to the new process started: what the loop spent
    on it when the restart is immediate; ``start_s`` the start alone.)
    """

    sim_time: float
    wall_time: float
    steps: int
    real_time_factor: float
    joint_states: int
    frames: dict[str, int]
    render_seconds: float
    dropped: dict[str, int]
    refused: dict[str, int] = dataclasses.field(default_factory=dict)
    refusals_suppressed: int = 0
    errors: dict[str, int] = dataclasses.field(default_factory=dict)
    renderer_restarts: int = 0
    renderer_recovery_s: float = 0.0
    renderer_pid: int = 0  # 0 while no renderer runs


@dataclasses.dataclass
class _Camera:
    name: str
    settings: CameraSettings
    hfov_deg: float
    with_depth: bool
    next_due: float = 0.0
    pending_once: bool = False
    retried: bool = False  # the one-shot frame in flight is already a retry after a renderer death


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
        self._deadman_reported_at: float | None = None
        self._trajectory_id: str | None = None
        self._sent_version = -1
        self._sent_setpoint: np.ndarray | None = None
        self._sent_fingers: tuple[float, float] | None = None
        self._freshness = Freshness(settings.max_staleness_s, settings.clock_samples)
        self._budget = EventBudget(settings.refusals_per_s)
        self._refused: collections.Counter[str] = collections.Counter()
        self._errors: collections.Counter[str] = collections.Counter()
        self._logged_errors: set[tuple[str, str]] = set()
        self.renderer: Renderer | None = None
        self._renderer_restarts = 0
        self._renderer_deaths = 0  # in a row, without a frame in between
        self._renderer_due = 0.0  # when a dead renderer may be started again
        self._renderer_died_at: float | None = None
        self._renderer_recovery_s = 0.0
        self._in_flight: str | None = None  # the camera whose frame the renderer owes

    def status(self) -> ArmStatus:
        wall = time.monotonic() - self._wall_start
        with self._lock:
            refused, errors = dict(self._refused), dict(self._errors)
        return ArmStatus(
            self.sim_time,
            wall,
            self.steps,
            self.sim_time / wall if wall > 0 else 0.0,
            self._joint_states,
            dict(self._frames_sent),
            self._render_seconds,
            dict(self.bus.dropped),
            refused,
            self._budget.suppressed,
            errors,
            self._renderer_restarts,
            self._renderer_recovery_s,
            (self.renderer.pid or 0) if self.renderer is not None else 0,
        )

    # -- bus callbacks (zenoh threads): admit and store, never touch pybullet ----------

    def _admitting(self, cls: type[T], check: typing.Callable[[T], None], store: typing.Callable[[T, float], None]) -> typing.Callable[[str, bytes], None]:
        """A raw-bytes handler: decode as ``cls``, ``check``, test the stamp's freshness, then ``store``."""
        stamped = "stamp" in getattr(cls, "__dataclass_fields__", {})

        def handler(full_key: str, payload: bytes) -> None:
            received_wall, received = time.time(), time.monotonic()
            key = suffix_of(self.bus.robot, full_key)
            try:
                msg = decode(payload, cls, max_bytes=self.bus.max_bytes)
                check(msg)
            except Exception as exc:  # MessageError, BadField, or a check that tripped over a value
                self.refuse(Refusal.from_error(key, exc, cls))
                return
            if stamped:
                verdict = self._freshness.check(cls.__name__, float(msg.stamp), received_wall)
                if verdict is not None:
                    self.refuse(Refusal(key, f"{cls.__name__}.stamp", verdict[1], verdict[0]))
                    return
            store(msg, received)

        return handler

    def refuse(self, refusal: Refusal) -> None:
        """Count a refused command and, within the event budget, say so on ``event/arm``."""
        with self._lock:
            self._refused[refusal.kind] += 1
        self.bus.drop(refusal.kind, refusal.detail)
        suppressed = self._budget.take()
        if suppressed is None:
            return
        data: dict[str, typing.Any] = refusal.data
        if suppressed:
            data["suppressed"] = suppressed
        try:
            self.event("refused", refusal.detail, **data)
        except Exception as exc:  # a refusal must never fail its caller (bus closing)
            self._error("refusal-event", exc)

    def _store_targets(self, msg: JointTargets, received: float) -> None:
        with self._lock:
            self._targets = (msg, received)

    def _store_trajectory(self, msg: Trajectory, _received: float) -> None:
        with self._lock:
            self._trajectory = msg

    def _store_gripper(self, msg: GripperCommand, _received: float) -> None:
        with self._lock:
            self._gripper = msg

    def _store_camera(self, msg: CameraRequest, _received: float) -> None:
        camera = self._cameras[msg.camera]
        with self._lock:
            width = msg.width or camera.settings.width
            height = msg.height or camera.settings.height
            camera.settings = CameraSettings(width, height, msg.rate_hz if msg.rate_hz > 0 else camera.settings.rate_hz)
            camera.pending_once = camera.pending_once or msg.rate_hz == 0
            camera.retried = False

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
        self.gripper = grippers.gripper_spec(self.settings.gripper)
        self.robot = scene.build_robot(self.client, self.gripper.info.name)
        names = {
            pybullet.getJointInfo(self.robot, j, physicsClientId=self.client)[1].decode(): j
            for j in range(pybullet.getNumJoints(self.robot, physicsClientId=self.client))
        }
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
            pybullet.resetJointState(self.robot, j, self.gripper.jaw_travel_m, physicsClientId=self.client)
            pybullet.changeDynamics(self.robot, j, lateralFriction=1.5, spinningFriction=0.003, physicsClientId=self.client)
        # The real Panda's jaws share one rack, so they always move symmetrically (the URDF's <mimic>, which
        # pybullet ignores). Without this coupling each jaw pushes with the same saturated force wherever it
        # is, and a held object slides along the closing axis with every sideways acceleration of the hand.
        gear = pybullet.createConstraint(
            self.robot, self.finger_ids[0], self.robot, self.finger_ids[1], pybullet.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0], physicsClientId=self.client
        )
        pybullet.changeConstraint(gear, gearRatio=-1, erp=0.1, maxForce=50, physicsClientId=self.client)
        self.controller = JointController(limits, HOME, self.settings.deadman_s)
        self.finger_target = self.gripper.jaw_travel_m
        self.finger_force = min(40.0, self.gripper.info.max_force_n)
        self.closing = False
        self.holding = False
        self._held_width = 0.0
        self._widths: collections.deque[tuple[float, float]] = collections.deque()
        self.world = World(self.client)
        self.renderer = self._new_renderer(self.settings.seed)

    def _declare(self) -> None:
        bus = self.bus
        joints = len(ARM_JOINTS)
        bus.subscribe("cmd/joint_targets", self._admitting(JointTargets, lambda m: admission.check_joint_targets(m, joints), self._store_targets))
        bus.subscribe("cmd/trajectory", self._admitting(Trajectory, lambda m: admission.check_trajectory(m, joints), self._store_trajectory))
        bus.subscribe("cmd/gripper", self._admitting(GripperCommand, admission.check_gripper, self._store_gripper))
        bus.subscribe("cmd/camera", self._admitting(CameraRequest, lambda m: admission.check_camera(m, tuple(self._cameras)), self._store_camera))
        bus.queryable(WORLD_KEY, self._on_world)
        bus.queryable(STATUS_KEY, lambda key, _p: [(key, encode(self.status()))])
        gripper_info = encode(self.gripper.info)
        bus.queryable(GRIPPER_KEY, lambda key, _p: [(key, gripper_info)])
        self._state_pub = bus.publisher("sensor/joint_state")
        self._frame_pubs = {name: bus.publisher(f"sensor/camera/{name}/rgbd") for name in self._cameras}

    def event(self, kind: str, detail: str = "", /, **data: typing.Any) -> None:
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
        log.info(
            "simulated arm ready on %s (physics %g Hz, %s)",
            self.bus.key("sensor/joint_state"),
            self.settings.physics_hz,
            "real time" if self.settings.realtime else "as fast as possible",
        )
        try:
            while not self.stop.is_set():
                now = time.monotonic()
                self._guarded("commands", self._apply_commands, now)
                self._guarded("control", self._control, now, dt)
                self._guarded("physics", self._physics)
                self.sim_time += dt
                self.steps += 1
                if now >= next_state:
                    next_state = max(next_state + state_period, now - state_period)  # keep the rate, skip a backlog
                    self._guarded("joint_state", self._publish_state)
                if now >= next_service:  # cameras and the world side need not be polled every physics step
                    next_service = now + SERVICE_PERIOD_S
                    self._guarded("cameras", self._cameras_step, now)
                    self._guarded("world", self._world_step)
                if self.settings.realtime:
                    lag = wall_start + self.sim_time - time.monotonic()
                    if lag > 0:
                        time.sleep(lag)
        finally:
            if self.renderer is not None:
                self.renderer.close()
            pybullet.disconnect(physicsClientId=self.client)

    # -- guards ------------------------------------------------------------------

    def _error(self, part: str, exc: BaseException) -> None:
        """Count an unexpected error in ``part`` of the step; log the first of each kind with its traceback."""
        with self._lock:
            self._errors[part] += 1
        kind = (part, type(exc).__name__)
        if kind not in self._logged_errors:
            self._logged_errors.add(kind)
            log.error("unexpected %s in the driver's %s step (further ones are counted in arm/status): %s", type(exc).__name__, part, exc, exc_info=exc)

    def _guarded(self, part: str, step: typing.Callable[..., None], *args: typing.Any) -> None:
        """Run one part of a step; an exception is counted and logged, and the loop goes on."""
        try:
            step(*args)
        except Exception as exc:  # the loop must outlive any one step
            self._error(part, exc)
            if part == "control":
                self._hold_safely()

    def _hold_safely(self) -> None:
        """Hold the arm where it is after a failure; if even that fails, keep the last set-point."""
        try:
            self.controller.stop_here(self._measured()[0])
            self._actuate(self.controller.setpoint)
        except Exception as exc:
            self._error("hold", exc)

    def _physics(self) -> None:
        pybullet.stepSimulation(physicsClientId=self.client)

    def _control(self, now: float, dt: float) -> None:
        """One controller step to the motors, and the dead-man's event when it has just engaged."""
        setpoint = self.controller.step(dt, self.sim_time, now, lambda: self._measured()[0])
        if not np.all(np.isfinite(setpoint)):
            raise FloatingPointError("the controller produced a non-finite set-point")
        self._actuate(setpoint)
        engaged = self.controller.deadman_at
        if engaged is not None and engaged != self._deadman_reported_at:
            self._deadman_reported_at = engaged
            since = time.monotonic() - self.controller.last_target_at  # receipt of the last target -> holding sent
            self.event("deadman", f"no joint targets for {since:.3f} s: holding position", since_last_s=round(since, 6), deadman_s=self.settings.deadman_s)

    def _measured(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        states = pybullet.getJointStates(self.robot, self.arm_ids, physicsClientId=self.client)
        return (np.array([s[0] for s in states]), np.array([s[1] for s in states]), np.array([s[3] for s in states]))

    def _apply_commands(self, now: float) -> None:
        with self._lock:
            targets, self._targets = self._targets, None
            trajectory, self._trajectory = self._trajectory, None
            gripper, self._gripper = self._gripper, None
        if targets is not None:
            self._apply_guarded("cmd/joint_targets", self._apply_targets, targets)
        if trajectory is not None:
            self._apply_guarded("cmd/trajectory", self._apply_trajectory, trajectory)
        if self.controller.mode is Mode.IDLE and self._trajectory_id is not None and not self.controller.trajectory_running:
            self.event("trajectory_done", self._trajectory_id)
            self._trajectory_id = None
        if gripper is not None:
            self._apply_guarded("cmd/gripper", self._apply_gripper, gripper)

    def _apply_guarded(self, key: str, apply: typing.Callable[[T], None], command: T) -> None:
        """Apply one command; one that raises is dropped, refused, counted, and the arm holds where it is."""
        try:
            apply(command)
        except Exception as exc:  # no command may stop the loop
            self._error("command", exc)
            self.refuse(Refusal.from_error(key, exc))
            self._hold_safely()

    def _apply_targets(self, targets: tuple[JointTargets, float]) -> None:
        msg, received = targets
        self.controller.stream_target(msg.position, received, msg.speed)
        if self.controller.clamped:
            self.event("limit", "joint targets clamped to the joint limits")

    def _apply_trajectory(self, trajectory: Trajectory) -> None:
        self.controller.start_trajectory(trajectory.times, trajectory.positions, self.sim_time)
        self._trajectory_id = trajectory.id

    def _apply_gripper(self, gripper: GripperCommand) -> None:
        """Work out the jaws' target and force first, then change them all at once."""
        travel, most = self.gripper.jaw_travel_m, self.gripper.info.max_force_n
        force = float(np.clip(float(gripper.force), min(1.0, most), most))
        width = {"open": 2 * travel, "close": 0.0}.get(gripper.action, float(gripper.width or 0.0))
        target = float(np.clip(width / 2, 0.0, travel))
        if not (np.isfinite(force) and np.isfinite(target)):
            raise ValueError("gripper target and force must be finite")
        self.finger_force, self.finger_target, self.closing = force, target, gripper.action == "close"

    def _actuate(self, setpoint: np.ndarray) -> None:
        """Hand changed setpoints to pybullet's motors (they keep their targets between steps)."""
        if self._sent_setpoint is None or not np.array_equal(setpoint, self._sent_setpoint):
            pybullet.setJointMotorControlArray(
                self.robot,
                self.arm_ids,
                pybullet.POSITION_CONTROL,
                targetPositions=setpoint.tolist(),
                forces=self.max_force.tolist(),
                positionGains=[0.3] * len(self.arm_ids),
                physicsClientId=self.client,
            )
            self._sent_setpoint = setpoint.copy()
        fingers = (self.finger_target, self.finger_force)
        if fingers != self._sent_fingers:
            for j in self.finger_ids:
                pybullet.setJointMotorControl2(
                    self.robot,
                    j,
                    pybullet.POSITION_CONTROL,
                    targetPosition=self.finger_target,
                    force=self.finger_force,
                    maxVelocity=FINGER_SPEED,
                    physicsClientId=self.client,
                )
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
        """Collect a finished frame and ask for the next one due; replace a renderer that died."""
        if self.renderer is None and (now < self._renderer_due or not self._start_renderer(now)):
            return
        try:
            self._render_step(now)
        except RendererDied as exc:
            self._renderer_died(str(exc), now)

    def _start_renderer(self, now: float) -> bool:
        """A new renderer process; if even starting one fails, try again after the back-off."""
        self._renderer_restarts += 1
        started = time.monotonic()
        try:
            self.renderer = self._new_renderer(self.settings.seed + self._renderer_restarts)
        except Exception as exc:  # no processes left, say: the arm goes on without frames
            self._error("renderer-start", exc)
            self._schedule_restart(now)
            return False
        self._sent_version = -1  # a new process has no scene yet: send every spec
        up = time.monotonic()
        down = up - self._renderer_died_at if self._renderer_died_at is not None else 0.0
        log.warning("renderer restarted (restart %d, pid %s)", self._renderer_restarts, self.renderer.pid)
        self.event(
            "renderer_restarted",
            f"camera renderer restarted (restart {self._renderer_restarts})",
            restarts=self._renderer_restarts,
            pid=self.renderer.pid,
            down_s=round(down, 6),
            start_s=round(up - started, 6),
        )
        return True

    def _new_renderer(self, seed: int) -> Renderer:
        """A renderer process; below the loop's priority when the loop is paced to the wall clock."""
        return Renderer(seed, niceness=RENDER_NICENESS if self.settings.realtime else 0, gripper=self.settings.gripper)

    def _schedule_restart(self, now: float) -> None:
        self._renderer_deaths += 1
        self._renderer_due = now + RESTART_BACKOFF_S[min(self._renderer_deaths, len(RESTART_BACKOFF_S)) - 1]

    def _renderer_died(self, reason: str, now: float) -> None:
        """Discard the dead process, ask again for the frame it owed (once), and restart now or after a back-off."""
        log.warning("camera renderer lost: %s", reason)
        self._renderer_died_at = time.monotonic()
        old, self.renderer = self.renderer, None
        if old is not None:
            try:
                old.discard()
            except Exception as exc:  # it is gone either way
                self._error("renderer-close", exc)
        owed = self._cameras.get(self._in_flight or "")
        self._in_flight = None
        if owed is not None:
            with self._lock:
                gave_up = owed.retried  # the retry died too: the request itself may be what kills it
                owed.pending_once, owed.retried = not gave_up, not gave_up
            if gave_up:
                self.event("render_failed", f"{owed.name}: the renderer died twice on this frame; not asked again", camera=owed.name, error=reason)
        self._schedule_restart(now)
        if self._renderer_due <= now:
            self._start_renderer(now)

    def _render_step(self, now: float) -> None:
        assert self.renderer is not None
        reply = self.renderer.poll()
        if isinstance(reply, RenderResult):
            self._in_flight = None
            self._publish_frame(reply)
        elif isinstance(reply, RenderError):
            self._in_flight = None
            self._sent_version = -1  # the renderer may have lost its scene: send every spec again
            self.event("render_failed", f"{reply.camera}: {reply.error}", camera=reply.camera, error=reply.error)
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
        self._in_flight = camera.name  # owed from here on, even if sending finds the renderer dead
        self.renderer.request(
            RenderRequest(
                seq=self._frame_seq,
                stamp=self.sim_time,
                camera=camera.name,
                width=size[0],
                height=size[1],
                hfov_deg=camera.hfov_deg,
                pose=self._camera_pose(camera.name).ravel().tolist(),
                with_depth=camera.with_depth,
                joints=self._all_joint_positions(),
                poses=self.world.poses(),
                scene_version=version,
                specs=[s.as_dict() for s in self.world.specs.values()] if version != self._sent_version else None,
            )
        )
        self._sent_version = version

    def _all_joint_positions(self) -> list[float]:
        """Every joint of the robot (arm, fixed and fingers), in pybullet's order, for the renderer's mirror."""
        count = pybullet.getNumJoints(self.robot, physicsClientId=self.client)
        return [s[0] for s in pybullet.getJointStates(self.robot, list(range(count)), physicsClientId=self.client)]

    def _publish_frame(self, result: RenderResult) -> None:
        if result.camera not in self._frame_pubs:
            raise ValueError(f"the renderer answered for an unknown camera {result.camera!r}")
        frame = RGBDFrame(
            result.stamp,
            result.camera,
            result.rgb.shape[1],
            result.rgb.shape[0],
            result.fx,
            result.fy,
            result.cx,
            result.cy,
            result.pose,
            result.rgb,
            result.depth,
            result.seq,
            f"{result.camera}_optical",
        )
        self._frame_pubs[result.camera].put(encode(frame))
        self._frames_sent[result.camera] += 1
        self._render_seconds = result.render_seconds
        self._renderer_deaths = 0
        self._cameras[result.camera].retried = False
        if self._renderer_died_at is not None:
            self._renderer_recovery_s = time.monotonic() - self._renderer_died_at
            self._renderer_died_at = None
            log.info("camera frames flowing again %.2f s after the renderer was lost", self._renderer_recovery_s)

    # -- world -------------------------------------------------------------------

    def _world_step(self) -> None:
        while True:
            try:
                request, future = self._world_queue.get_nowait()
            except queue.Empty:
                return
            try:
                reply = self.world.handle(request)
            except Exception as exc:  # answer, never leave the caller waiting
                self._error("world", exc)
                reply = WorldReply(False, error=f"the simulation failed on this request ({type(exc).__name__})")
            future.set_result(reply)
