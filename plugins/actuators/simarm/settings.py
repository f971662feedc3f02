"""Settings of the simulated arm driver, read from the ``plugins: {simarm: ...}`` config section."""

from __future__ import annotations

import dataclasses
import typing

from groundling.plugins.actuators.simarm.grippers import gripper_spec


@dataclasses.dataclass
class CameraSettings:
    """A camera's image size and frame rate; rate 0 means frames only on request."""

    width: int = 640
    height: int = 480
    rate_hz: float = 0.0

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1920 and 16 <= self.height <= 1440):
            raise ValueError(f"camera size {self.width}x{self.height} is out of range (16..1920 x 16..1440)")
        if self.rate_hz < 0:
            raise ValueError("camera rate_hz must be >= 0")


@dataclasses.dataclass
class ArmSettings:
    """How the driver simulates: physics clock, pacing, publishing rates, cameras, dead-man, command admission, gripper.

    ``max_staleness_s`` is how much longer than the least delayed recent
    command a command may have taken to arrive (see
    :mod:`~.admission`); ``clock_samples`` how many recent commands that
    least delay is taken over; ``refusals_per_s`` caps the ``refused``
    events a flood of bad commands can cause (the rest are counted).
    """

    physics_hz: float = 240.0
    realtime: bool = False
    gui: bool = False
    joint_state_hz: float = 200.0
    # 0.45 s from the last target's receipt: the link may fail up to one 50 ms stream period after
    # that receipt, so the arm holds within 0.5 s of the loss itself (issue 14's bound)
    deadman_s: float = 0.45
    seed: int = 0
    max_staleness_s: float = 0.25
    clock_samples: int = 100
    refusals_per_s: float = 10.0
    gripper: str = "panda"  # what the arm carries: panda or narrow (see grippers.py)
    shoulder: CameraSettings = dataclasses.field(default_factory=lambda: CameraSettings(640, 480, 30.0))
    palm: CameraSettings = dataclasses.field(default_factory=lambda: CameraSettings(640, 480, 0.0))

    def __post_init__(self) -> None:
        if not 60 <= self.physics_hz <= 2000:
            raise ValueError("physics_hz must be between 60 and 2000")
        if self.joint_state_hz < 100:
            raise ValueError("joint_state_hz must be >= 100")
        if self.deadman_s <= 0:
            raise ValueError("deadman_s must be > 0")
        if not 0 < self.max_staleness_s <= 60:
            raise ValueError("max_staleness_s must be in (0, 60]")
        if isinstance(self.clock_samples, bool) or not isinstance(self.clock_samples, int) or not 1 <= self.clock_samples <= 10_000:
            raise ValueError("clock_samples must be an integer in 1..10000")
        if not 0 < self.refusals_per_s <= 1000:
            raise ValueError("refusals_per_s must be in (0, 1000]")
        gripper_spec(self.gripper)  # a ValueError naming the known ones

    @classmethod
    def from_mapping(cls, data: typing.Mapping[str, typing.Any]) -> ArmSettings:
        """Strict: an unknown key is an error naming the known ones."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown simarm setting {unknown[0]!r}; expected one of: {', '.join(sorted(names))}")
        values = dict(data)
        for camera in ("shoulder", "palm"):
            if camera in values:
                section = values[camera]
                if not isinstance(section, dict) or set(section) - {"width", "height", "rate_hz"}:
                    raise ValueError(f"simarm {camera} takes width, height and rate_hz")
                values[camera] = CameraSettings(**{**dataclasses.asdict(getattr(cls(), camera)), **section})
        return cls(**values)
