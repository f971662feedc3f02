"""The renderer process: a render-only copy of the workcell that turns state into camera frames.

:class:`Renderer` is the driver's handle: it starts the process, sends one
:class:`~.render_protocol.RenderRequest` at a time and collects the result
without blocking. :func:`serve` is the process: it mirrors the robot's joints
and the objects' poses into its own pybullet client, renders, and applies the
PrimeSense sensor model to depth.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import time
import typing

import numpy as np
import pybullet

from groundling.bus.codec import decode, encode
from groundling.plugins.actuators.simarm import scene
from groundling.plugins.actuators.simarm.camera_model import Intrinsics, PrimeSenseModel, linear_depth, opengl_projection, opengl_view
from groundling.plugins.actuators.simarm.render_protocol import RenderRequest, RenderResult

NEAR_M, FAR_M = 0.05, 8.0


class Renderer:
    """The driver's side of the renderer process."""

    def __init__(self, seed: int = 0) -> None:
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(target=serve, args=(child, seed), name="groundling-simarm-renderer", daemon=True)
        self._process.start()
        child.close()
        self.busy = False

    def request(self, req: RenderRequest) -> None:
        """Send one request; call :meth:`poll` until its result arrives."""
        self._conn.send_bytes(encode(req))
        self.busy = True

    def poll(self) -> RenderResult | None:
        """The finished frame, if there is one (never blocks)."""
        if not self.busy or not self._conn.poll():
            return None
        self.busy = False
        return decode(self._conn.recv_bytes(), RenderResult)

    def close(self) -> None:
        try:
            self._conn.close()
        finally:
            self._process.join(5)
            if self._process.is_alive():
                self._process.terminate()


class _Mirror:
    """The render-only scene in this process."""

    def __init__(self) -> None:
        self.client = scene.connect()
        scene.build_static(self.client)
        self.robot = scene.build_robot(self.client)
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
            intr.width, intr.height, viewMatrix=opengl_view(T), projectionMatrix=opengl_projection(intr, NEAR_M, FAR_M),
            renderer=pybullet.ER_TINY_RENDERER, shadow=0, lightDirection=[0.4, 0.2, 1.0], physicsClientId=self.client,
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)[:, :, :3].copy()
        depth = linear_depth(np.asarray(depth_buffer, dtype=np.float32).reshape(intr.height, intr.width), NEAR_M, FAR_M)
        return rgb, depth


def serve(conn: multiprocessing.connection.Connection, seed: int) -> None:
    """The renderer process's loop: one request in, one frame out, until the pipe closes."""
    mirror = _Mirror()
    rng = np.random.default_rng(seed)
    sensor = PrimeSenseModel()
    while True:
        try:
            req = decode(conn.recv_bytes(), RenderRequest)
        except (EOFError, OSError):
            return
        started = time.perf_counter()
        if req.specs is not None and req.scene_version != mirror.version:
            mirror.rebuild(req.specs)
            mirror.version = req.scene_version
        mirror.pose(req)
        intr = Intrinsics.from_fov(req.width, req.height, req.hfov_deg)
        rgb, depth = mirror.render(req, intr)
        measured: typing.Any = sensor.apply(depth, intr, rng) if req.with_depth else None
        result = RenderResult(req.seq, req.stamp, req.camera, intr.fx, intr.fy, intr.cx, intr.cy, req.pose, rgb, measured,
                              time.perf_counter() - started)
        try:
            conn.send_bytes(encode(result))
        except (EOFError, OSError):
            return
