"""The driver's joint controller: smooths the learner's commands into setpoints a real arm could follow.

Closed loop, the learner streams joint targets about every 50 ms; the
controller moves its setpoint toward the latest target no faster than each
joint's velocity limit and with bounded acceleration, so a jumpy stream never
becomes a jumpy arm. When the stream stops for ``deadman_s`` the controller
holds where the arm *is* (not where it was told to go): that is the dead-man.
Open loop, it interpolates a timed trajectory. Every target is clamped to the
joint limits first, and a target or trajectory that is not finite or not the
right shape is refused with ``ValueError`` before it changes any state: the
driver checks its commands before they get here, and this is the second
line, so a NaN can never become a set-point.

The controller is plain numpy with an explicit clock, so it is tested without
a simulator.
"""

from __future__ import annotations

import dataclasses
import enum
import typing

import numpy as np


class Mode(enum.Enum):
    IDLE = "idle"  # holding the last setpoint, nothing commanded yet
    STREAMING = "streaming"  # following a closed-loop target stream
    TRAJECTORY = "trajectory"
    HOLDING = "holding"  # the dead-man engaged: the stream stopped


@dataclasses.dataclass
class ControllerLimits:
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray  # rad/s
    acceleration: np.ndarray  # rad/s^2


class JointController:
    """Turns targets and trajectories into per-step setpoints."""

    def __init__(self, limits: ControllerLimits, initial: np.ndarray, deadman_s: float = 0.5) -> None:
        self.limits = limits
        self.deadman_s = deadman_s
        self.setpoint = np.clip(np.asarray(initial, dtype=float), limits.lower, limits.upper)
        self.speed = np.zeros_like(self.setpoint)
        self.target = self.setpoint.copy()
        self.speed_scale = 1.0
        self.mode = Mode.IDLE
        self.last_target_at = -np.inf
        self.deadman_at: float | None = None  # wall time the dead-man last engaged
        self.clamped = False
        self._trajectory: tuple[np.ndarray, np.ndarray, float] | None = None

    def _joints(self, q: typing.Any, what: str) -> np.ndarray:
        """``q`` as finite joint angles of the right number, or ValueError."""
        q = np.asarray(q, dtype=float)
        if q.shape != self.setpoint.shape or not np.all(np.isfinite(q)):
            raise ValueError(f"{what} must be {self.setpoint.size} finite joint angles")
        return q

    def clamp(self, q: np.ndarray) -> np.ndarray:
        """Joint limits are enforced on every target; ``clamped`` says whether this one needed it."""
        q = self._joints(q, "a target")
        clipped = np.clip(q, self.limits.lower, self.limits.upper)
        self.clamped = bool(np.any(clipped != q))
        return clipped

    def stream_target(self, q: np.ndarray, now: float, speed: float = 1.0) -> None:
        """A closed-loop target from the learner's stream, received at wall time ``now``."""
        speed = float(speed)
        if not (np.isfinite(speed) and np.isfinite(now)):
            raise ValueError("speed and receipt time must be finite")
        self.target = self.clamp(q)
        self.speed_scale = float(np.clip(speed, 1e-3, 1.0))
        self.last_target_at = now
        self.mode = Mode.STREAMING
        self._trajectory = None

    def start_trajectory(self, times: np.ndarray, positions: np.ndarray, sim_now: float) -> None:
        """An open-loop timed trajectory, starting from the current setpoint at ``sim_now``."""
        times = np.asarray(times, dtype=float)
        positions = np.asarray(positions, dtype=float)
        if (
            times.ndim != 1
            or len(times) == 0
            or positions.shape != (len(times), self.setpoint.size)
            or not np.all(np.isfinite(times))
            or times[0] < 0
            or np.any(np.diff(times) <= 0)
        ):
            raise ValueError("a trajectory needs finite times from >= 0, increasing, and one finite waypoint per time")
        positions = np.array([self.clamp(p) for p in positions])
        if times[0] > 0:  # start from where the arm is commanded now
            times = np.concatenate([[0.0], times])
            positions = np.vstack([self.setpoint, positions])
        self._trajectory = (times, positions, sim_now)
        self.mode = Mode.TRAJECTORY

    def hold(self, q: np.ndarray) -> None:
        """Stop where the arm is."""
        self.setpoint = self.clamp(q)
        self.target = self.setpoint.copy()
        self.speed[:] = 0.0
        self._trajectory = None

    def stop_here(self, q: np.ndarray) -> None:
        """Hold at ``q`` and leave any stream or trajectory: what the driver does after a command failed."""
        self.hold(q)
        self.mode = Mode.HOLDING

    def step(self, dt: float, sim_now: float, wall_now: float, measured: typing.Callable[[], np.ndarray]) -> np.ndarray:
        """Advance by ``dt`` seconds of simulated time; returns the new setpoint.

        ``measured`` reads the joints; it is called only when the dead-man
        engages, so an idle step costs next to nothing.
        """
        if self.mode is Mode.STREAMING and wall_now - self.last_target_at > self.deadman_s:
            self.mode = Mode.HOLDING
            self.deadman_at = wall_now
            self.hold(measured())
            return self.setpoint
        feed = None
        if self.mode is Mode.TRAJECTORY and self._trajectory is not None:
            times, positions, start = self._trajectory
            t = sim_now - start
            if t >= times[-1]:
                self.target = positions[-1].copy()
                self._trajectory = None
                self.mode = Mode.IDLE
            else:
                self.target = np.array([np.interp(t, times, positions[:, j]) for j in range(positions.shape[1])])
                k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2))
                feed = (positions[k + 1] - positions[k]) / (times[k + 1] - times[k])  # the trajectory's own velocity
                # but never faster than lets the joint stop at the trajectory's last waypoint
                to_end = positions[-1] - self.setpoint
                a_dt = self.limits.acceleration * dt
                can_stop = a_dt * (np.sqrt(0.25 + 2.0 * np.abs(to_end) / (a_dt * dt)) - 0.5)
                feed = np.where(feed * to_end > 0, np.sign(feed) * np.minimum(np.abs(feed), can_stop), feed)
        if self._trajectory is not None or not self.settled:
            self._approach(dt, feed)
        return self.setpoint

    @property
    def settled(self) -> bool:
        """At the target and at rest: nothing to compute this step."""
        return not self.speed.any() and np.array_equal(self.setpoint, self.target)

    @property
    def trajectory_running(self) -> bool:
        return self._trajectory is not None

    def _approach(self, dt: float, feed: np.ndarray | None = None) -> None:
        """Move the setpoint toward the target under velocity and acceleration limits.

        Per joint, the commanded speed is the smallest of the velocity limit,
        the speed reachable by accelerating from the current one, and the speed
        that can still stop in the remaining distance. The last is the discrete
        form of sqrt(2 a d) (stepping down by a·dt each step covers exactly d),
        so the arm arrives without a final jolt. A moving target (a trajectory
        between its waypoints) is followed with its own velocity ``feed`` added:
        chasing it as if it were about to stop would leave every joint behind by
        v^2 / 2a, each by a different amount, and bend the path in space.
        """
        error = self.target - self.setpoint
        distance = np.abs(error)
        v_max = self.limits.velocity * self.speed_scale
        a_max = self.limits.acceleration
        step_speed = a_max * dt
        stopping = step_speed * (np.sqrt(0.25 + 2.0 * distance / (step_speed * dt)) - 0.5)
        moving = np.zeros_like(error) if feed is None else np.asarray(feed, dtype=float)
        desired = np.clip(moving + np.sign(error) * np.minimum(v_max, stopping), -v_max, v_max)
        change = np.clip(desired - self.speed, -a_max * dt, a_max * dt)
        self.speed = self.speed + change
        step = self.speed * dt
        overshoot = (moving == 0.0) & (np.abs(step) >= distance)  # landing on a target at rest
        self.setpoint = np.where(overshoot, self.target, self.setpoint + step)
        self.speed = np.where(overshoot, 0.0, self.speed)
