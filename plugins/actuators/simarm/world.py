"""The world side: how scenarios and the simulated human place, move and remove objects.

This is the simulator's ground truth and lives apart from the learner: it is
reached through :class:`WorldClient` on ``groundling/<robot>/world/request``
(a query carrying a :class:`WorldRequest`), and the learner never calls it —
perception sees objects only through camera frames.

Operations: ``spawn`` (objects: specs), ``move`` (objects: id + position +
orientation), ``remove`` (ids), ``list`` (every object with its pose now),
``reset`` (remove all).
"""

from __future__ import annotations

import builtins
import dataclasses
import typing

import pybullet

from groundling.bus.codec import MessageError, decode, encode, message
from groundling.bus.session import Bus
from groundling.plugins.actuators.simarm.scene import ObjectSpec, build_object

WORLD_KEY = "world/request"
OPERATIONS = ("spawn", "move", "remove", "list", "reset")


@message("world_request", schema=1)
@dataclasses.dataclass
class WorldRequest:
    op: str
    objects: list[dict] = dataclasses.field(default_factory=list)
    ids: list[str] = dataclasses.field(default_factory=list)

    def __post_init__(self) -> None:
        if self.op not in OPERATIONS:
            raise ValueError(f"op must be one of {', '.join(OPERATIONS)}, not {self.op!r}")


@message("world_reply", schema=1)
@dataclasses.dataclass
class WorldReply:
    ok: bool
    error: str = ""
    objects: list[dict] = dataclasses.field(default_factory=list)


class World:
    """The objects in the physics client, keyed by their ids. Driver-thread only."""

    def __init__(self, client: int) -> None:
        self.client = client
        self.specs: dict[str, ObjectSpec] = {}
        self.bodies: dict[str, int] = {}
        self.version = 0

    def handle(self, request: WorldRequest) -> WorldReply:
        """Carry out one request; a bad one is refused with a reason and changes nothing."""
        try:
            if request.op == "spawn":
                specs = [ObjectSpec.from_dict(o) for o in request.objects]
                clash = [s.id for s in specs if s.id in self.specs]
                if clash or len({s.id for s in specs}) != len(specs):
                    raise ValueError(f"object id(s) already in use: {', '.join(clash) or 'duplicated in the request'}")
                for spec in specs:
                    self.bodies[spec.id] = build_object(self.client, spec)
                    self.specs[spec.id] = spec
                self.version += 1
            elif request.op == "move":
                for o in request.objects:
                    self._move(o)
            elif request.op == "remove":
                self._require(request.ids)
                for oid in request.ids:
                    pybullet.removeBody(self.bodies.pop(oid), physicsClientId=self.client)
                    del self.specs[oid]
                self.version += 1
            elif request.op == "reset":
                for body in self.bodies.values():
                    pybullet.removeBody(body, physicsClientId=self.client)
                self.bodies.clear()
                self.specs.clear()
                self.version += 1
            return WorldReply(True, objects=self.snapshot())
        except (ValueError, TypeError, KeyError) as exc:
            return WorldReply(False, error=str(exc))

    def _require(self, ids: typing.Iterable[str]) -> None:
        missing = [i for i in ids if i not in self.bodies]
        if missing:
            raise ValueError(f"no such object(s): {', '.join(missing)}")

    def _move(self, o: typing.Mapping[str, typing.Any]) -> None:
        oid = o.get("id")
        if not isinstance(oid, str):
            raise ValueError("move takes each object's id")
        self._require([oid])
        position = o.get("position", self.specs[oid].position)
        orientation = o.get("orientation", [0.0, 0.0, 0.0, 1.0])
        if len(position) != 3 or len(orientation) != 4:
            raise ValueError("move takes position [x, y, z] and orientation [x, y, z, w]")
        body = self.bodies[oid]
        pybullet.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=self.client)
        pybullet.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)

    def poses(self) -> dict[str, list[float]]:
        """id -> [x, y, z, qx, qy, qz, qw] now."""
        out = {}
        for oid, body in self.bodies.items():
            position, orientation = pybullet.getBasePositionAndOrientation(body, physicsClientId=self.client)
            out[oid] = [*position, *orientation]
        return out

    def snapshot(self) -> list[dict]:
        poses = self.poses()
        return [{**self.specs[oid].as_dict(), "position": p[:3], "orientation": p[3:]} for oid, p in poses.items()]


class WorldClient:
    """Scenarios' and the simulated human's handle on the world, over the bus."""

    def __init__(self, bus: Bus, timeout: float = 5.0) -> None:
        self.bus = bus
        self.timeout = timeout

    def request(self, request: WorldRequest) -> list[dict]:
        replies = self.bus.query(WORLD_KEY, encode(request), timeout=self.timeout, wait_for_answer=self.timeout)
        if not replies:
            raise ConnectionError(f"no simulated arm answered on {self.bus.key(WORLD_KEY)}")
        try:
            reply = decode(replies[0][1], WorldReply)
        except MessageError as exc:
            raise ConnectionError(f"bad world reply: {exc}") from None
        if not reply.ok:
            raise ValueError(reply.error)
        return reply.objects

    def spawn(self, *specs: ObjectSpec) -> list[dict]:
        return self.request(WorldRequest("spawn", objects=[s.as_dict() for s in specs]))

    def move(self, oid: str, position: typing.Sequence[float], orientation: typing.Sequence[float] = (0, 0, 0, 1)) -> list[dict]:
        return self.request(WorldRequest("move", objects=[{"id": oid, "position": list(position), "orientation": list(orientation)}]))

    def remove(self, *ids: str) -> list[dict]:
        return self.request(WorldRequest("remove", ids=list(ids)))

    def list(self) -> list[dict]:
        return self.request(WorldRequest("list"))

    def reset(self) -> builtins.list[dict]:  # `list` is a method here
        return self.request(WorldRequest("reset"))
