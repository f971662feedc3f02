"""How far off an object's heading and centre are, seen by the shoulder camera and by the closer look.

Run as ``python -m groundling.plugins.actuators.pickplace.evaluation.headings --scenes 20 --json``.

Scenes are the attribute classifiers' held-out ones
(:data:`~groundling.plugins.perception.tabletop.training.TEST_SEEDS`), spawned
in a real ``groundling arm`` subprocess. For every toy with a long side
(triangle, rectangle, arch: a square or round footprint has no heading to get
wrong) the segment from the shoulder frame is matched to the toy standing
there, and the palm camera's closer look
(:class:`~groundling.plugins.actuators.pickplace.closer_look.CloserLook`) is
taken from where the shoulder saw it. Both estimates come from camera frames
only; the truth (the world's poses) is read only here, to score them.

Prints per shape and overall: how many toys, the median and 90th percentile
heading error in degrees and centre error in millimetres, for the shoulder and
for the closer look, and how often the closer look found nothing plain.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import typing

import numpy as np

SHAPES = ("triangle", "rectangle", "arch")
MATCH_RADIUS_M = 0.015


def _yaw_of(quaternion: typing.Sequence[float]) -> float:
    x, y, z, w = quaternion
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _axis_error_deg(a: float, b: float) -> float:
    """The angle between two headings of a footprint's axis (they repeat every half turn), degrees."""
    d = (a - b + math.pi / 2) % math.pi - math.pi / 2
    return abs(math.degrees(d))


def _summary(rows: list[dict[str, typing.Any]]) -> dict[str, typing.Any]:
    def stats(key: str) -> dict[str, float]:
        v = np.array([r[key] for r in rows if r[key] is not None], dtype=float)
        if not len(v):
            return {"median": math.nan, "p90": math.nan}
        return {"median": round(float(np.median(v)), 2), "p90": round(float(np.percentile(v, 90)), 2)}

    return {
        "n": len(rows),
        "shoulder_heading_deg": stats("shoulder_deg"),
        "look_heading_deg": stats("look_deg"),
        "shoulder_centre_mm": stats("shoulder_mm"),
        "look_centre_mm": stats("look_mm"),
        "look_found": sum(r["look_deg"] is not None for r in rows),
    }


def closer_view(look: typing.Any, obj: typing.Any) -> typing.Any:
    """The closer look as the tree takes it: the palm camera over the object, again over where it was found if off centre."""
    from groundling.plugins.perception.tabletop.behaviours import top_view_of

    frame = look.frame_over(obj.position[:2], obj.bottom_z, float(obj.yaw))
    view = top_view_of(frame, obj) if frame is not None else None
    if view is None or not view.found:
        return None
    if float(np.linalg.norm(view.xy - view.camera_xy)) > look.recentre_m:
        frame = look.frame_over(view.xy, obj.bottom_z, float(view.yaw))
        again = top_view_of(frame, obj, view.xy) if frame is not None else None
        view = again if again is not None and again.found else view
    return view


def run(n_scenes: int, split: str = "test", progress: typing.TextIO | None = sys.stderr) -> dict[str, typing.Any]:
    from groundling.plugins.actuators.pickplace.closer_look import CloserLook
    from groundling.plugins.actuators.simarm import tabletop_scenes
    from groundling.plugins.actuators.simarm.session import SimSession
    from groundling.plugins.perception.tabletop.behaviours import load_attribute_model, segment_objects, with_attributes
    from groundling.plugins.perception.tabletop.training import SPLITS

    model = load_attribute_model()

    rows: list[dict[str, typing.Any]] = []
    with SimSession(seed=0) as sim:
        look = CloserLook(sim.arm)
        for k, seed in enumerate(list(SPLITS[split])[:n_scenes]):
            scene = tabletop_scenes.generate_scene(seed)
            sim.world.reset()
            tabletop_scenes.spawn_scene(sim.world, scene)
            if not sim.arm.tuck(timeout=60):
                raise RuntimeError("the arm did not fold out of the camera's view")
            frame = sim.arm.request_frame("shoulder", timeout=60)
            belief, reason = segment_objects(frame)
            if belief is None:
                raise RuntimeError(f"scene {seed}: {reason}")
            belief = with_attributes(frame, belief, model)
            truth = {o["id"]: o for o in sim.world.list()}
            for obj in belief.objects:
                near = [(float(np.linalg.norm(np.asarray(truth[o.id]["position"][:2]) - obj.position[:2])), o) for o in scene.objects if o.id in truth]
                if not near:
                    continue
                d, toy = min(near, key=lambda t: t[0])
                if d > MATCH_RADIUS_M or toy.shape not in SHAPES:
                    continue
                true_xy = np.asarray(truth[toy.id]["position"][:2])
                true_yaw = _yaw_of(truth[toy.id]["orientation"])
                view = closer_view(look, obj)
                rows.append(
                    {
                        "seed": seed,
                        "shape": toy.shape,
                        "shoulder_deg": _axis_error_deg(obj.yaw, true_yaw),
                        "shoulder_mm": d * 1000,
                        "look_deg": None if view is None else _axis_error_deg(view.yaw, true_yaw),
                        "look_mm": None if view is None else float(np.linalg.norm(view.xy - true_xy)) * 1000,
                    }
                )
            if progress is not None:
                print(f"\rscenes {k + 1}/{n_scenes}: {len(rows)} toys", end="", file=progress, flush=True)
    if progress is not None:
        print(file=progress)
    return {"split": split, "all": _summary(rows), **{s: _summary([r for r in rows if r["shape"] == s]) for s in SHAPES}}


def main(argv: typing.Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m groundling.plugins.actuators.pickplace.evaluation.headings", description=__doc__.split("\n")[0])
    p.add_argument("--scenes", type=int, default=20, help="how many of the held-out attribute scenes")
    p.add_argument("--split", choices=("validation", "test"), default="test", help="the attribute scenes' split (default: %(default)s)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    report = run(args.scenes, args.split)
    if args.json:
        print(json.dumps(report))
    else:
        for name, s in report.items():
            if name == "split":
                continue
            print(
                f"{name:10s} n={s['n']:3d}  heading shoulder {s['shoulder_heading_deg']['median']:5.1f} (p90 "
                f"{s['shoulder_heading_deg']['p90']:5.1f}) deg, closer look {s['look_heading_deg']['median']:5.1f} (p90 "
                f"{s['look_heading_deg']['p90']:5.1f}) deg; found {s['look_found']}/{s['n']}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
