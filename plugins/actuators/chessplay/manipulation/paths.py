"""Paths for the hand: straight lines through inverse-kinematics waypoints, and joint-space legs kept above the pieces.

Between pieces the hand moves at the clearance height (see
:meth:`~.workspace.Workspace.travel_height`). Near the pieces the waypoints
are ``step_m`` apart (``travel_step_m`` at the clearance height), so descents
and lifts are straight lines; each waypoint is solved from the one before, so
the arm keeps its configuration, and a path it cannot follow continuously is
refused rather than flipped. Parking and leaving it are joint-space legs,
checked to keep the whole hand above the pieces (through a point high over
the board's centre, the portal, when the direct way would not).
"""

from __future__ import annotations

import math
import typing

import numpy as np

from groundling.plugins.actuators.chessplay.manipulation.outcomes import ManipulationFailure
from groundling.plugins.actuators.chessplay.manipulation.workspace import Workspace, wrap
from groundling.robot.kinematics import IKError, forward, jacobian, link_frames, top_down

if typing.TYPE_CHECKING:
    from groundling.robot.client import Arm

__all__ = ["Leg", "PathPlanner"]


class Leg(typing.NamedTuple):
    """A piece of path: joint waypoints, their tool points, the speed cap into each, and how it was made."""

    qs: list[np.ndarray]
    ps: list[np.ndarray]
    speeds: list[float]
    joint_space: bool = False
    fast: bool = False  # high above the pieces: accelerate as hard as joint-space moves do


def _end(legs: list[Leg], q: np.ndarray) -> np.ndarray:
    """The joints the legs end at (``q`` when there are none)."""
    return legs[-1].qs[-1] if legs else q


class PathPlanner:
    """Plans the hand's legs with the arm's inverse kinematics (:meth:`Arm.solve`); it sends nothing."""

    def __init__(self, arm: Arm, workspace: Workspace) -> None:
        self.arm = arm
        self.ws = workspace

    def _rest(self) -> np.ndarray:
        return np.asarray(self.arm.model.rest, dtype=float)

    # -- straight lines and joint-space legs -------------------------------------------------

    def line(self, start: np.ndarray, end: np.ndarray, yaw0: float, yaw1: float, q_seed: np.ndarray, speed: float) -> Leg:
        """IK waypoints along a straight line (yaw turned evenly on the way); their tool points and segment speeds.

        Where the solver jumps to another configuration a step is tried again
        in halves; a path the arm cannot follow continuously is refused.
        """
        st = self.ws.settings
        d = float(np.linalg.norm(end - start))
        turn = wrap(yaw1 - yaw0)
        step = st.step_m if speed <= st.approach_speed else st.travel_step_m
        n = max(1, math.ceil(d / step), math.ceil(abs(turn) / 0.15))

        def solve(f: float, seed: np.ndarray) -> np.ndarray:
            try:
                return self.arm.solve(start + (end - start) * f, top_down(yaw0 + turn * f), seed)
            except IKError as exc:
                raise ManipulationFailure("unreachable", f"the path to {np.round(end, 3).tolist()} leaves the arm's reach ({exc})") from None

        twist = np.concatenate([end - start, [0.0, 0.0, turn]])  # the whole line's motion (top-down turns are about z)

        def walk(f0: float, q0: np.ndarray, f1: float, depth: int) -> list[tuple[float, np.ndarray]]:
            q1 = solve(f1, q0)
            # continuous: the joints moved about as the Jacobian says this bit of the line needs (no turning over)
            expected = np.linalg.pinv(jacobian(self.arm.model, q0)) @ (twist * (f1 - f0))
            if np.max(np.abs(q1 - q0 - expected)) <= 0.02 + 0.3 * np.max(np.abs(expected)):
                return [(f1, q1)]
            if depth >= 6:
                raise ManipulationFailure("unreachable", f"the arm would have to turn over on the way to {np.round(end, 3).tolist()}")
            mid = (f0 + f1) / 2
            first = walk(f0, q0, mid, depth + 1)
            return first + walk(mid, first[-1][1], f1, depth + 1)

        out: list[tuple[float, np.ndarray]] = []
        q = q_seed
        for k in range(1, n + 1):
            part = walk((k - 1) / n, q, k / n, 0)
            out.extend(part)
            q = part[-1][1]
        qs = [q for _, q in out]
        ps = [start + (end - start) * f for f, _ in out]
        return Leg(qs, ps, [speed] * len(qs), False, speed > st.approach_speed)

    def joint_leg(self, q0: np.ndarray, q1: np.ndarray) -> Leg:
        """Joint-space interpolation from ``q0`` to ``q1`` in steps of at most 0.05 rad."""
        n = max(2, math.ceil(float(np.max(np.abs(q1 - q0))) / 0.05))
        qs = [q0 + (q1 - q0) * (k / n) for k in range(1, n + 1)]
        ps = [forward(self.arm.model, q)[:3, 3] for q in qs]
        return Leg(qs, ps, [self.ws.settings.travel_speed] * n, True)

    # -- composite ways ------------------------------------------------------------------------

    def up_to(self, z_board: float, q: np.ndarray) -> list[Leg]:
        """A vertical leg up to board-frame height ``z_board`` from where the hand is (none if it is there or higher)."""
        pose = forward(self.arm.model, q)
        here = pose[:3, 3]
        local = self.ws.to_board(here)
        if local[2] >= z_board - 0.005:
            return []
        top = self.ws.to_base([local[0], local[1], z_board])
        yaw = math.atan2(pose[1, 0], pose[0, 0])
        try:
            return [self.line(here, top, yaw, yaw, q, self.ws.settings.approach_speed)]
        except ManipulationFailure:
            # the arm cannot follow the line continuously from here (a joint at its limit): a short joint-space
            # move to a solution above, checked to stay within a few millimetres of the vertical
            q_top = self.arm.solve(top, top_down(yaw), self._rest())
            leg = self.joint_leg(q, q_top)
            off = max(float(np.linalg.norm((p - here)[:2])) for p in leg.ps)
            if off > 0.01:
                raise
            return [leg]

    def to_above(self, target_above: np.ndarray, yaw: float, q: np.ndarray, q_above: np.ndarray | None, travel_z: float) -> tuple[list[Leg], float]:
        """Legs from the arm's joints ``q`` to ``target_above`` (travel height) with tool yaw ``yaw`` or its twin.

        Returns the legs and the yaw they end at (``yaw + pi`` grips the same
        and is taken when turning the wrist the short way would run joint 7
        into its limit).
        """
        pose = forward(self.arm.model, q)
        downward = pose[2, 2] < -0.99  # the hand points down: travel in straight lines
        local = self.ws.to_board(pose[:3, 3])
        s = self.ws.board().square_m
        over_table = abs(local[0]) < 10 * s and abs(local[1]) < 8 * s
        if not (downward and over_table):
            # from elsewhere (parked): a joint-space leg, checked to keep the whole hand above the pieces
            return self.joint_way(q, target_above, yaw, q_above, travel_z)
        legs = self.up_to(travel_z, q)
        start_q = _end(legs, q)
        start_p = legs[-1].ps[-1] if legs else pose[:3, 3]
        start_yaw = math.atan2(pose[1, 0], pose[0, 0])
        if np.linalg.norm(target_above - start_p) < 1e-4 and abs(wrap(yaw - start_yaw)) < 1e-3:
            return legs, yaw
        first = min((yaw, yaw + math.pi), key=lambda y: abs(wrap(y - start_yaw)))
        for candidate in (first, first + math.pi):
            try:
                line = self.line(start_p, target_above, start_yaw, candidate, start_q, self.ws.settings.travel_speed)
                return legs + [line], wrap(candidate)
            except ManipulationFailure:
                continue
        # the wrist cannot turn on the way (a joint at its limit): go in joint space from the travel height
        more, yaw = self.joint_way(start_q, target_above, yaw, q_above, travel_z)
        return legs + more, yaw

    def down_legs(
        self, q: np.ndarray, legs: list[Leg] | None, above: np.ndarray, bottom: np.ndarray, yaw: float, q_above: np.ndarray | None, travel_z: float
    ) -> tuple[list[Leg], float]:
        """Legs from ``q`` to ``above`` (``legs`` if planned already) and straight down to ``bottom``; the yaw they end at.

        Where the arm cannot follow the descent from the configuration it
        arrives in (a joint at its limit: seen after a servo's look, from
        the camera's pose), it goes above in joint space to the ready pose's
        configuration instead and descends from there.
        """
        approach = self.ws.settings.approach_speed
        try:
            if legs is None:
                legs, yaw = self.to_above(above, yaw, q, q_above, travel_z)
            return legs + [self.line(above, bottom, yaw, yaw, _end(legs, q), approach)], yaw
        except ManipulationFailure as failure:
            first = failure
        for candidate in (yaw, yaw + math.pi):
            candidate = wrap(candidate)
            try:
                q_top = self.arm.solve(above, top_down(candidate), self._rest())
                more, _ = self.joint_way(q, above, candidate, q_top, travel_z)
                return more + [self.line(above, bottom, candidate, candidate, q_top, approach)], candidate
            except (ManipulationFailure, IKError):
                continue
        raise first

    def joint_way(self, q: np.ndarray, target_above: np.ndarray, yaw: float, q_above: np.ndarray | None, travel_z: float) -> tuple[list[Leg], float]:
        """A joint-space way from ``q`` to above the target that keeps the whole hand above the pieces.

        Straight there if the hand stays high enough, else through a point
        15 cm higher, else through the portal high over the board's centre.
        """
        st = self.ws.settings
        if q_above is None:
            q_above = self.arm.solve(target_above, top_down(yaw), self._rest())
        floor = travel_z - st.clearance_m / 2 - self.ws.hand.fingertip_below_m
        leg = self.joint_leg(q, q_above)
        if self.lowest(leg.qs) >= floor:
            return [leg], yaw
        high = target_above + self.ws.board().normal * 0.15
        q_high = self.arm.solve(high, top_down(yaw), q_above)
        leg = self.joint_leg(q, q_high)
        if self.lowest(leg.qs) >= floor:
            return [leg, self.line(high, target_above, yaw, yaw, q_high, st.travel_speed)], yaw
        portal, q_portal = self.portal(yaw)
        leg = self.joint_leg(q, q_portal)
        line = self.line(portal, target_above, yaw, yaw, q_portal, st.travel_speed)
        return [leg, line], yaw

    def portal(self, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """A point high above the board's centre, hand down, and the joints there: the way in and out of parking."""
        board = self.ws.board()
        point = board.centre + board.normal * 0.35
        return point, self.arm.solve(point, top_down(yaw), self._rest())

    def lowest(self, qs: typing.Sequence[np.ndarray]) -> float:
        """The lowest board-frame height any part of the hand or forearm reaches over the table along ``qs``.

        Parts beside the table area (the arm's own base, its shoulder) do not count.
        """
        e = self.ws.board()
        hand = np.array(
            [[0.0, y, 0.0072, 1.0] for y in (-0.045, 0.045)] + [[x, y, z, 1.0] for x in (-0.0316, 0.0316) for y in (-0.104, 0.104) for z in (-0.039, -0.131)]
        )
        lowest = math.inf
        reach = 9.0 * e.square_m
        for q in qs:
            frames = link_frames(self.arm.model, q)
            tool = frames[-1] @ self.arm.model.tool
            points = np.vstack([(tool @ hand.T).T[:, :3], frames[3:, :3, 3]])
            local = e.to_board(points)
            over = (np.abs(local[:, 0]) < reach) & (np.abs(local[:, 1]) < reach)
            if over.any():
                lowest = min(lowest, float(local[over, 2].min()))
        return lowest

    def park_legs(self, q: np.ndarray, target: np.ndarray, holding_offset: float | None) -> list[Leg]:
        """From ``q`` to the parking joints ``target``: straight up if down among the pieces, then in joint space.

        Through the portal when the direct way would bring the hand down over the table.
        """
        legs: list[Leg] = []
        if self.ws.estimate is not None and forward(self.arm.model, q)[2, 2] < -0.99:
            legs = self.up_to(self.ws.travel_height(holding_offset), q)
            start = _end(legs, q)
            leg = self.joint_leg(start, target)
            if self.lowest(leg.qs) < self.ws.travel_height(None) - self.ws.settings.clearance_m / 2:
                pose = forward(self.arm.model, start)
                yaw = math.atan2(pose[1, 0], pose[0, 0])
                portal, _ = self.portal(yaw)
                legs.append(self.line(pose[:3, 3], portal, yaw, yaw, start, self.ws.settings.travel_speed))
                leg = self.joint_leg(legs[-1].qs[-1], target)
            legs.append(leg)
        elif np.max(np.abs(target - q)) > 1e-3:
            legs.append(self.joint_leg(q, target))
        return legs
