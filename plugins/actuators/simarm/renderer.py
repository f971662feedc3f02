"""The renderer process: a render-only copy of the workcell that turns state into camera frames.

:class:`Renderer` is the driver's handle: it starts the process, sends one
:class:`~.render_protocol.RenderRequest` at a time and collects the result
without blocking. :func:`serve` is the process: it mirrors the robot's joints
and the objects' poses into its own pybullet client, renders, and applies the
PrimeSense sensor model to depth.

The process is expendable. A request it cannot serve (it raised inside
pybullet or the sensor model) is answered with a :class:`RenderError` and
the process serves on; a request is checked (size, pose) before it is
rendered. If the process dies anyway (killed, crashed in native code, pipe
closed) or stops answering, :meth:`Renderer.poll` and :meth:`Renderer.request`
raise :class:`RendererDied`, and the driver starts a new one: the physics
loop never waits on this process and never fails because of it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import multiprocessing
import multiprocessing.connection
import os
import time
import typing

import numpy as np
import pybullet

from groundling.bus.codec import MessageError, decode, encode, message
from groundling.plugins.actuators.simarm import scene
from groundling.plugins.actuators.simarm.camera_model import Intrinsics, PrimeSenseModel, linear_depth, opengl_projection, opengl_view
from groundling.plugins.actuators.simarm.render_protocol import RenderRequest, RenderResult

NEAR_M, FAR_M = 0.05, 8.0
MAX_WIDTH, MAX_HEIGHT = 1920, 1440
# The first request waits for the process to start (imports, scene) as well as to render; later ones only render.
START_TIMEOUT_S = 60.0
RENDER_TIMEOUT_S = 20.0
RENDER_NICENESS = 5  # below a real-time driver: frames may wait for the CPU, the control loop must not


@message("simarm_render_error", schema=1)
@dataclasses.dataclass
class RenderError:
    """The renderer's answer to a request it could not serve (one line)."""

    seq: int
    camera: str
    error: str


class RendererDied(RuntimeError):
    """The renderer process is gone (or hung); start another."""


class Renderer:
    """The driver's side of the renderer process."""

    def __init__(
        self, seed: int = 0, *, start_timeout: float = START_TIMEOUT_S, render_timeout: float = RENDER_TIMEOUT_S, niceness: int = 0, gripper: str = "panda"
    ) -> None:
        """``niceness`` > 0 runs the process below the caller's priority (see :func:`_lower_priority`); ``gripper`` is the arm's."""
        self.start_timeout, self.render_timeout = start_timeout, render_timeout
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(target=serve, args=(child, seed, gripper), name="groundling-simarm-renderer", daemon=True)
        self._process.start()
        child.close()
        if niceness > 0:
            _lower_priority(self._process.pid, niceness)
        self.busy = False
        self.answered = 0  # replies received: the first one proves the process is up
        self._sent_at = 0.0

    @property
    def pid(self) -> int | None:
        return self._process.pid

    @property
    def alive(self) -> bool:
        return self._process.is_alive()

    def request(self, req: RenderRequest) -> None:
        """Send one request; call :meth:`poll` until its result arrives. Raises RendererDied."""
        if not self._process.is_alive():
            raise RendererDied(f"the renderer process exited (code {self._process.exitcode})")
        try:
            self._conn.send_bytes(encode(req))
        except (OSError, EOFError, ValueError) as exc:  # BrokenPipeError is an OSError; ValueError: closed handle
            raise RendererDied(f"cannot send to the renderer ({type(exc).__name__}: {exc})") from None
        self.busy = True
        self._sent_at = time.monotonic()

    def poll(self) -> RenderResult | RenderError | None:
        """The finished frame (or the renderer's error), if there is one (never blocks). Raises RendererDied."""
        if not self.busy:
            return None
        try:
            ready = self._conn.poll()
            payload = self._conn.recv_bytes() if ready else None
        except (OSError, EOFError, ValueError) as exc:
            raise RendererDied(f"the renderer's pipe closed ({type(exc).__name__})") from None
        if payload is None:
            timeout = self.render_timeout if self.answered else self.start_timeout
            if time.monotonic() - self._sent_at > timeout:
                raise RendererDied(f"the renderer did not answer in {timeout:g} s")
            if not self._process.is_alive():
                raise RendererDied(f"the renderer process exited (code {self._process.exitcode})")
            return None
        self.busy = False
        self.answered += 1
        try:
            reply = decode(payload)
        except MessageError as exc:
            raise RendererDied(f"the renderer sent an unreadable reply ({exc})") from None
        if not isinstance(reply, (RenderResult, RenderError)):
            raise RendererDied(f"the renderer sent a {type(reply).__name__}")
        return reply

    def discard(self) -> None:
        """Be rid of a dead or hung process at once: close the pipe, kill it, reap it."""
        try:
            self._conn.close()
        finally:
            if self._process.is_alive():
                self._process.kill()  # SIGKILL ends a stopped or stuck process too; SIGTERM would wait
            self._process.join(1.0)

    def close(self, timeout: float = 5.0) -> None:
        """Close the pipe (the process then exits by itself); terminate, then kill it if it does not."""
        try:
            self._conn.close()
        finally:
            self._process.join(timeout)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join(1.0)
            if self._process.is_alive():
                self._process.kill()
                self._process.join(1.0)


def _lower_priority(pid: int | None, niceness: int) -> None:
    """Put the renderer below the driver, from its first instruction (its imports are a second of CPU).

    On a busy machine frames may then come later, but a real-time control loop
    and its joint-state stream are not starved by a render, or by a renderer
    starting up. Set from the parent, because a spawned child runs its imports
    before any code of ours. (An unpaced driver spins on a whole core; there
    the renderer keeps the driver's priority, or it would wait on that spin.)
    """
    if pid is None:
        return
    # gone already, not permitted, or not POSIX: render at the driver's priority
    with contextlib.suppress(OSError, AttributeError):
        os.setpriority(os.PRIO_PROCESS, pid, os.getpriority(os.PRIO_PROCESS, 0) + niceness)


class _Mirror:
    """The render-only scene in this process."""

    def __init__(self, gripper: str = "panda") -> None:
        self.client = scene.connect()
        scene.build_static(self.client)
        self.robot = scene.build_robot(self.client, gripper)
        self.joints = pybullet.getNumJoints(self.robot, physicsClientId=self.client)
        self.bodies: dict[str, int] = {}
        self.version = -1

    def rebuild(self, specs: list[dict]) -> None:
        for body in self.bodies.values():
            pybullet.removeBody(body, physicsClientId=self.client)
        self.bodies = {s["id"]: scene.build_object(self.client, scene.ObjectSpec.from_dict(s), static=True) for s in specs}

    def pose(self, req: RenderRequest) -> None:
        for index, angle in enumerate(req.joints[: self.joints]):
            pybullet.resetJointState(self.robot, index, angle, physicsClientId=self.client)
        for oid, p in req.poses.items():
            if oid in self.bodies:
                pybullet.resetBasePositionAndOrientation(self.bodies[oid], p[:3], p[3:], physicsClientId=self.client)

    def render(self, req: RenderRequest, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
        T = np.asarray(req.pose, dtype=float).reshape(4, 4)
        _, _, rgba, depth_buffer, _ = pybullet.getCameraImage(
            intr.width,
            intr.height,
            viewMatrix=opengl_view(T),
            projectionMatrix=opengl_projection(intr, NEAR_M, FAR_M),
            renderer=pybullet.ER_TINY_RENDERER,
            shadow=0,
            lightDirection=[0.4, 0.2, 1.0],
            physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)[:, :, :3].copy()
        depth = linear_depth(np.asarray(depth_buffer, dtype=np.float32).reshape(intr.height, intr.width), NEAR_M, FAR_M)
        return rgb, depth


def check_request(req: RenderRequest) -> None:
    """Refuse (ValueError) what pybullet must not be asked to draw."""
    for name, value, high in (("width", req.width, MAX_WIDTH), ("height", req.height, MAX_HEIGHT)):
        if isinstance(value, bool) or not isinstance(value, int) or not 16 <= value <= high:
            raise ValueError(f"{name} must be an integer in 16..{high}, not {value!r}")
    if not (isinstance(req.hfov_deg, (int, float)) and 1.0 <= req.hfov_deg <= 170.0):
        raise ValueError(f"hfov_deg must be in 1..170, not {req.hfov_deg!r}")
    if len(req.pose) != 16 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in req.pose):
        raise ValueError("pose must be 16 finite numbers")


def _render_one(mirror: _Mirror, sensor: PrimeSenseModel, rng: np.random.Generator, req: RenderRequest) -> RenderResult:
    started = time.perf_counter()
    check_request(req)
    if req.specs is not None and req.scene_version != mirror.version:
        mirror.rebuild(req.specs)
        mirror.version = req.scene_version
    mirror.pose(req)
    intr = Intrinsics.from_fov(req.width, req.height, req.hfov_deg)
    rgb, depth = mirror.render(req, intr)
    measured: typing.Any = sensor.apply(depth, intr, rng) if req.with_depth else None
    return RenderResult(req.seq, req.stamp, req.camera, intr.fx, intr.fy, intr.cx, intr.cy, req.pose, rgb, measured, time.perf_counter() - started)


def serve(conn: multiprocessing.connection.Connection, seed: int, gripper: str = "panda") -> None:
    """The renderer process's loop: one request in, one frame (or one error) out, until the pipe closes.

    Under a real-time driver it runs at a lower scheduling priority (see
    :func:`_lower_priority`).
    """
    mirror = _Mirror(gripper)
    rng = np.random.default_rng(seed)
    sensor = PrimeSenseModel()
    while True:
        try:
            payload = conn.recv_bytes()
        except (EOFError, OSError):
            return
        reply: RenderResult | RenderError
        try:
            req = decode(payload, RenderRequest)
        except MessageError as exc:
            reply = RenderError(-1, "", f"unreadable request ({exc})")
        else:
            try:
                reply = _render_one(mirror, sensor, rng, req)
            except Exception as exc:  # one bad request must not end the process
                reply = RenderError(req.seq, str(req.camera), " ".join(f"{type(exc).__name__}: {exc}".split())[:300])
                mirror.version = -1  # the scene may be half rebuilt: take the next specs in full
        try:
            conn.send_bytes(encode(reply))
        except (EOFError, OSError):
            return
