"""Valid example messages of every registered type, for the codec's fuzzer and property tests.

A fuzzer is only as good as what it starts from: mutating real encoded messages
reaches the field checks and ``__post_init__`` invariants, where random bytes
stop at the magic. So :func:`examples` gives, for every registered message type,
a few valid instances (small arrays: a 6x4 frame exercises the same paths as a
640x480 one). Types the table below does not know get one built from their
annotations and limits (:func:`generic_example`), so a message type added later
is fuzzed without anyone remembering to list it; :func:`examples` reports the
types it could build neither way.

:func:`import_message_modules` imports every module of the packages it is given
that registers message types (found by reading the sources for ``@message(``), so
that the registry holds them all.
"""

from __future__ import annotations

import dataclasses
import importlib
import pathlib
import typing

import numpy as np

from groundling.bus.codec import registered_types
from groundling.bus.fields import LIMITS, Limits

__all__ = ["examples", "generic_example", "import_message_modules"]


def import_message_modules(packages: typing.Iterable[str] = ("groundling",)) -> list[str]:
    """Import every module under ``packages`` that declares a message type; their names.

    The core names no plugin: a caller that wants the plugins' message types too passes their
    package (``import_message_modules(["groundling", "groundling.plugins"])``, as the fuzzer does).
    """
    roots = []
    for package in packages:
        module = importlib.import_module(package)
        if module.__file__ is None:  # a namespace package: no __init__ to start from
            raise ValueError(f"{package} is not a regular package")
        roots.append((pathlib.Path(module.__file__).resolve().parent, package))
    imported = []
    for base, package in roots:
        for path in sorted(base.rglob("*.py")):
            if "@message(" not in path.read_text(encoding="utf-8", errors="replace"):
                continue
            parts = path.relative_to(base).with_suffix("").parts
            name = ".".join((package, *parts)).removesuffix(".__init__")
            if name in (__name__, "groundling.bus.codec") or name in imported:  # an installed tree nests plugins/ once
                continue
            importlib.import_module(name)
            imported.append(name)
    return imported


def _frame(width: int, height: int, depth: bool, seed: int) -> dict[str, typing.Any]:
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.5, 2.0, (height, width)).astype(np.float32)
    d[0, 0] = np.nan  # missing depth is NaN (REP-118)
    return {"rgb": rng.integers(0, 256, (height, width, 3), dtype=np.uint8), "depth": d if depth else None}


def _pose() -> list[float]:
    return [1.0, 0.0, 0.0, 0.5, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.8, 0.0, 0.0, 0.0, 1.0]


def _table() -> dict[str, list[dict[str, typing.Any]]]:
    """Keyword arguments of valid instances, by message type name."""
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    spec = {
        "id": "cube-1",
        "shape": "box",
        "size": [0.04, 0.04, 0.04],
        "rgba": [0.8, 0.1, 0.1, 1.0],
        "mass": 0.05,
        "position": [0.5, 0.0, 0.02],
        "orientation": [0.0, 0.0, 0.0, 1.0],
        "friction": 1.0,
        "mesh": "",
    }
    return {
        "task_request": [
            {"tree": "demo", "blackboard": {"/task/who": "Ada", "/task/n": 3, "/task/xs": [1.5, None, True]}, "id": "t-1", "stamp": 10.0},
            {"tree_text": "name: ok\nroot: succeed\n", "id": "inline_2", "stamp": 11.0, "timeout_s": 30.0},
        ],
        "task_event": [
            {"id": "t-1", "state": "running", "tree": "demo", "nodes": [{"name": "root", "status": "RUNNING"}], "stamp": 12.0},
            {"id": "t-1", "state": "failed", "tree": "demo", "reason": "no", "bad_input": True, "stamp": 13.0},
        ],
        "task_cancel": [{"id": "t-1", "reason": "user", "stamp": 14.0}],
        "joint_targets": [{"stamp": 100.0, "position": q.copy(), "speed": 0.5}],
        "trajectory": [{"stamp": 100.0, "times": np.array([0.5, 1.0, 2.0]), "positions": np.stack([q, q + 0.1, q + 0.2]), "id": "traj-1"}],
        "gripper_command": [
            {"stamp": 100.0, "action": "open"},
            {"stamp": 100.0, "action": "width", "width": 0.05, "force": 20.0},
        ],
        "gripper_info": [
            {
                "name": "two-finger",
                "stroke_m": 0.05,
                "max_force_n": 20.0,
                "tool_offset_m": 0.1,
                "palm_half_length_m": 0.04,
                "palm_half_width_m": 0.02,
                "palm_above_m": 0.06,
                "finger_half_width_m": 0.005,
                "finger_bands_m": [-0.007, 0.02],
                "finger_thickness_m": [0.004, 0.006],
            }
        ],
        "camera_request": [{"camera": "shoulder", "rate_hz": 5.0, "width": 320, "height": 240}, {"camera": "palm"}],
        "arm_event": [{"stamp": 3.0, "kind": "deadman", "detail": "holding", "data": {"since_last_s": 0.51, "joints": [1, 2]}}],
        "joint_state": [
            {
                "stamp": 3.0,
                "names": [f"panda_joint{i}" for i in range(1, 8)],
                "position": q.copy(),
                "velocity": np.zeros(7),
                "effort": np.full(7, 0.5),
                "gripper_width": 0.08,
                "holding": False,
                "mode": "streaming",
            }
        ],
        "rgbd_frame": [
            {
                "stamp": 3.0,
                "camera": "shoulder",
                "width": 6,
                "height": 4,
                "fx": 5.0,
                "fy": 5.0,
                "cx": 2.5,
                "cy": 1.5,
                "pose": _pose(),
                **_frame(6, 4, True, 1),
                "seq": 7,
                "frame_id": "shoulder_optical",
            },
            {"stamp": 3.0, "camera": "palm", "width": 5, "height": 3, "fx": 4.0, "fy": 4.0, "cx": 2.0, "cy": 1.0, "pose": _pose(), **_frame(5, 3, False, 2)},
        ],
        "simarm_render_request": [
            {
                "seq": 1,
                "stamp": 2.0,
                "camera": "shoulder",
                "width": 64,
                "height": 48,
                "hfov_deg": 60.0,
                "pose": _pose(),
                "with_depth": True,
                "joints": [0.1] * 12,
                "poses": {"cube-1": [0.5, 0.0, 0.02, 0.0, 0.0, 0.0, 1.0]},
                "scene_version": 3,
                "specs": [spec],
            },
        ],
        "simarm_render_result": [
            {
                "seq": 1,
                "stamp": 2.0,
                "camera": "shoulder",
                "fx": 50.0,
                "fy": 50.0,
                "cx": 31.5,
                "cy": 23.5,
                "pose": _pose(),
                **_frame(16, 16, True, 3),
                "render_seconds": 0.01,
            },
        ],
        "simarm_render_error": [{"seq": 1, "camera": "shoulder", "error": "ValueError: bad"}],
        "world_request": [{"op": "spawn", "objects": [spec]}, {"op": "remove", "ids": ["cube-1"]}],
        "world_reply": [{"ok": True, "objects": [spec]}, {"ok": False, "error": "no such object(s): x"}],
        "arm_status": [
            {
                "sim_time": 1.0,
                "wall_time": 1.1,
                "steps": 240,
                "real_time_factor": 0.9,
                "joint_states": 200,
                "frames": {"shoulder": 5, "palm": 0},
                "render_seconds": 0.5,
                "dropped": {"malformed": 1},
            }
        ],
        "link_event": [{"stamp": 5.0, "state": "lost", "silence_s": 0.3, "detail": "no joint states"}],
        "chess_event": [{"kind": "turn", "fen": "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1", "stamp": 5.0}],
    }


def examples() -> tuple[dict[str, list[object]], list[str]]:
    """Valid instances of every registered type by type name, and the names of types with none.

    Table entries that no longer fit their type (a field renamed since) are
    skipped; a type left with none gets a :func:`generic_example`.
    """
    table = _table()
    out: dict[str, list[object]] = {}
    missing = []
    for name, cls in sorted(registered_types().items()):
        built = []
        for kwargs in table.get(name, []):
            try:
                built.append(cls(**kwargs))
            except (TypeError, ValueError):
                continue
        if not built:
            try:
                built.append(generic_example(cls))
            except (TypeError, ValueError):
                missing.append(name)
                continue
        out[name] = built
    return out, missing


def generic_example(cls: type) -> object:
    """An instance built from the annotations and limits alone (small values within the limits)."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
            continue
        values[f.name] = _value_for(hints[f.name], f.metadata.get(LIMITS, Limits()))
    return cls(**values)


def _value_for(tp: typing.Any, lim: Limits) -> typing.Any:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is float:
        return float(lim.min + 1 if lim.min is not None and lim.min_open else lim.min if lim.min is not None else 0.5)
    if tp is int:
        return int(lim.min + 1 if lim.min is not None and lim.min_open else lim.min if lim.min is not None else 1)
    if tp is bool:
        return False
    if tp is str:
        return "x" * max(1, lim.min_len)
    if origin is typing.Literal:
        return args[0]
    if type(None) in args:
        return None
    if tp is list or origin is list:
        item = args[0] if args else int
        return [_value_for(item, Limits()) for _ in range(lim.min_len)]
    if tp is dict or origin is dict:
        return {}
    if tp is typing.Any:
        return None
    if tp is np.ndarray:
        dims = lim.shape or (1,) * (lim.ndim[0] if lim.ndim else 1)
        shape = tuple(1 if d is None else d[0] if isinstance(d, tuple) else d for d in dims)
        return np.zeros(shape, dtype=(lim.dtypes or ("float64",))[0])
    raise TypeError(f"no example for {tp!r}")
