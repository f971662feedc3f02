"""Zenoh access control generated from roles: who may send what to whom on a robot's keys.

A deployment has three roles — ``arm`` (the driver), ``learner`` (the agent)
and ``operator`` (a client that submits tasks) — each a list of certificate
common names. :data:`FLOWS` says, key by key, which roles send and which
receive; :func:`access_control` turns that into zenoh's ``access_control``
section with ``default_permission: deny``, so anything not listed (another
robot's keys, a key nobody named, a role sending what it should not) is
dropped.

How zenoh applies it, and so why every flow becomes several rules: each
process checks messages against the *remote* peer of the link — ``ingress``
for what a peer sends it, ``egress`` for what it sends a peer. The same
policy is written into every role's config, so both ends of each link
enforce it: the arm drops a ``cmd/**`` put from anyone but the learner
(ingress), and the learner sends sensor subscriptions only to the arm
(egress). Declarations are messages too: a subscriber is only served once its
``declare_subscriber`` reaches the publisher, and a queryable once its
``declare_queryable`` reaches the querier, so those are allowed along each
flow as well (receivers declare to senders; answerers to queriers).

Peers are named by their certificate's common name (``cert_common_names``),
the one identity zenoh knows at *both* ends of a link: a user name from
user/password authentication is known only to the peer that accepted the
connection (checked with eclipse-zenoh 1.10), so a rule on user names would
silently fail on the side that connected. Passwords still gate admission at
every listener.
"""

from __future__ import annotations

import dataclasses
import typing

from groundling.bus import keys

__all__ = ["DEFAULT_ROLES", "FLOWS", "ROLES", "Flow", "access_control", "check_roles"]

ROLES = ("arm", "learner", "operator")
DEFAULT_ROLES: dict[str, list[str]] = {role: [role] for role in ROLES}

Kind = typing.Literal["publish", "query"]


@dataclasses.dataclass(frozen=True)
class Flow:
    """One kind of traffic on ``key`` (a suffix under ``groundling/<robot>/``).

    ``publish``: ``senders`` put (and delete), ``receivers`` subscribe.
    ``query``: ``senders`` query, ``receivers`` answer (declare a queryable and reply).
    ``declared`` is the widest key expression the subscribing (or answering)
    side may declare, when wider than ``key``: a subscriber on ``event/**``
    must reach the arm for the arm to send it ``event/arm``.
    """

    key: str
    kind: Kind
    senders: tuple[str, ...]
    receivers: tuple[str, ...]
    why: str
    declared: str = ""


FLOWS: tuple[Flow, ...] = (
    Flow("sensor/**", "publish", ("arm",), ("learner",), "joint states and camera frames, from the arm only"),
    Flow("event/arm", "publish", ("arm",), ("learner", "operator"), "the arm's refusals and state changes", "event/**"),
    Flow("arm/status", "query", ("learner", "operator"), ("arm",), "the driver's status"),
    Flow("arm/gripper", "query", ("learner", "operator"), ("arm",), "the gripper's stroke, force and geometry"),
    Flow("world/**", "query", ("learner",), ("arm",), "the simulated world's set-up (scenes, pieces)"),
    Flow("cmd/**", "publish", ("learner",), ("arm",), "joint targets, trajectories, gripper and camera requests"),
    Flow("task/**", "publish", ("learner", "operator"), ("learner",), "task requests and cancels, fire and forget"),
    Flow("task/**", "query", ("learner", "operator"), ("learner",), "task requests and cancels, answered"),
    Flow("event/**", "publish", ("learner",), ("learner", "operator", "arm"), "task states, link reports, game events"),
    Flow("event/task/**", "query", ("learner", "operator"), ("learner",), "a task's latest state"),
    Flow("speech/**", "publish", ("learner",), ("learner",), "dialogue between the learner's processes"),
)

# what a peer of the sending role may never send, whatever a wider flow allows (zenoh: deny wins)
DENIED: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("event/arm", ("learner", "operator")),  # only the arm speaks for the arm
)


def check_roles(roles: typing.Any) -> dict[str, list[str]]:
    """``roles`` validated: a mapping of each known role to a non-empty list of common names."""
    if not isinstance(roles, dict):
        raise ValueError(f"bus.acl must map roles ({', '.join(ROLES)}) to lists of certificate common names")
    unknown = sorted(set(roles) - set(ROLES))
    if unknown:
        raise ValueError(f"bus.acl: unknown role {unknown[0]!r}; roles are {', '.join(ROLES)}")
    checked: dict[str, list[str]] = {}
    for role in ROLES:
        names = roles.get(role, [])
        if not isinstance(names, list) or not all(isinstance(n, str) and n.strip() for n in names):
            raise ValueError(f"bus.acl.{role} must be a list of certificate common names")
        checked[role] = list(names)
    if not checked["arm"] or not checked["learner"]:
        raise ValueError("bus.acl must name at least one arm and one learner")
    return checked


def _rule(rule_id: str, messages: list[str], flow: str, key: str, permission: str = "allow") -> dict[str, typing.Any]:
    return {"id": rule_id, "messages": messages, "flows": [flow], "permission": permission, "key_exprs": [key]}


Leg = tuple[list[str], str, tuple[str, ...], str]


def _legs(flow: Flow) -> list[Leg]:
    """(messages, zenoh flow, subject roles, key) for each leg of ``flow``."""
    key, declared = flow.key, flow.declared or flow.key
    if flow.kind == "publish":
        data, declare = ["put", "delete"], ["declare_subscriber"]
        return [
            (data, "ingress", flow.senders, key),
            (data, "egress", flow.receivers, key),  # the data itself
            (declare, "ingress", flow.receivers, declared),
            (declare, "egress", flow.senders, declared),  # subscriptions, upstream
        ]
    return [
        (["query"], "ingress", flow.senders, key),
        (["query"], "egress", flow.receivers, key),
        (["reply"], "ingress", flow.receivers, key),
        (["reply"], "egress", flow.senders, key),
        (["declare_queryable"], "ingress", flow.receivers, declared),
        (["declare_queryable"], "egress", flow.senders, declared),
    ]


def access_control(robot: str, roles: typing.Mapping[str, list[str]] | None = None) -> dict[str, typing.Any]:
    """zenoh's ``access_control`` section for ``robot``'s keys under ``roles`` (default: each role its own name)."""
    roles = check_roles(dict(roles) if roles is not None else dict(DEFAULT_ROLES))
    prefix = keys.robot_prefix(robot)
    subjects = [{"id": role, "cert_common_names": names} for role, names in roles.items() if names]
    present = {s["id"] for s in subjects}
    rules: list[dict[str, typing.Any]] = []
    policies: list[dict[str, typing.Any]] = []
    for index, flow in enumerate(FLOWS):
        for messages, direction, who, key in _legs(flow):
            who = tuple(r for r in who if r in present)
            if not who:
                continue
            rule_id = f"{index}-{flow.kind}-{messages[0]}-{direction}"
            rules.append(_rule(rule_id, messages, direction, f"{prefix}/{key}"))
            policies.append({"rules": [rule_id], "subjects": list(who)})
    for index, (key, who_never) in enumerate(DENIED):
        denied = [r for r in who_never if r in present]
        if denied:
            rule_id = f"deny-{index}"
            rules.append(_rule(rule_id, ["put", "delete"], "ingress", f"{prefix}/{key}", "deny"))
            policies.append({"rules": [rule_id], "subjects": denied})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}
