"""How fast tabletop segmentation runs on shoulder frames (without rendering), and how right it is.

Frames: ``--frames`` seeded layouts of 4-6 primitives (boxes, bricks, upright
cylinders, spheres in the task's colours, 3-6 cm) and an open bin of five fixed
boxes are spawned in a real ``groundling arm`` subprocess
(:class:`~groundling.plugins.actuators.simarm.session.SimSession`), the arm
tucked, and one 640x480 shoulder frame is requested per layout. Frames are
recorded once and cached as ``.npz`` (RGB, depth, intrinsics, camera pose, the
truth positions) in ``$TMPDIR/groundling-segmentation-rate/``; later runs
reuse them (``--fresh`` records again). Only the recording needs the
simulator; the timing loop reads arrays.

Timed over every frame ``--repeats`` times, in this process:

* **segment**: :func:`segment_frame` from scratch (RANSAC plane search
  included); ``hz`` is one over its mean time, ``p95_ms`` its 95th percentile;
* ``tracked_ms``: the same with the previous frame's plane as ``table_model``;
* ``features_ms``: :func:`feature_vector` of every segment of a frame;
* **baseline**: a plain OpenCV pass over the same frame -- Lab conversion, a
  5 x 5 median of the depth, a threshold and connected components -- the least
  any depth-and-colour segmenter must do. ``baseline_hz`` is one over it.

Accuracy against the truth recorded with the frames (never shown to
perception): ``found`` (objects with exactly one segment within 10 mm),
``spurious`` (segments near no object), ``centroid_error_mm`` (mean and max, xy),
``bin_error_mm``.

Run from the repository root as ``python bench/segmentation_rate.py``.
Progress goes to stderr; the last line of stdout is one JSON object with
``hz``, ``baseline_hz`` and the figures above; ``targets_met`` is hz >= 30,
every object found, nothing spurious.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
import time
import typing
from pathlib import Path

import cv2
import numpy as np

from groundling.array_files import write_npz
from groundling.bus.sensors import RGBDFrame
from groundling.plugins.perception.tabletop.features import feature_vector
from groundling.plugins.perception.tabletop.segmentation import segment_frame

HZ_TARGET = 30.0
CACHE = Path(tempfile.gettempdir()) / "groundling-segmentation-rate"
COLOURS = {
    "red": (0.80, 0.10, 0.10),
    "green": (0.15, 0.60, 0.20),
    "blue": (0.10, 0.20, 0.80),
    "yellow": (0.90, 0.80, 0.10),
    "orange": (0.95, 0.50, 0.10),
    "brown": (0.45, 0.28, 0.12),
    "purple": (0.50, 0.15, 0.60),
    "white": (0.92, 0.92, 0.90),
}
BIN_INNER = (0.18, 0.14)
BIN_WALL = (0.01, 0.05)  # thickness, height


def log(message: str) -> None:
    print(f"segmentation_rate: {message}", file=sys.stderr, flush=True)


def layout(seed: int):
    """Seeded primitives (id, shape, size, rgb, xyz, yaw) and a bin centre, apart from each other."""
    rng = np.random.default_rng(seed)
    bin_xy = np.array([rng.uniform(0.55, 0.70), rng.choice([-1, 1]) * rng.uniform(0.18, 0.28)])
    objects, placed = [], [bin_xy]
    for k in range(int(rng.integers(4, 7))):
        kind = rng.choice(["box", "brick", "cylinder", "sphere"])
        s = float(rng.uniform(0.03, 0.055))
        for _ in range(100):
            xy = np.array([rng.uniform(0.25, 0.70), rng.uniform(-0.30, 0.30)])
            if all(np.linalg.norm(xy - p) > (0.16 if i == 0 else 0.09) for i, p in enumerate(placed)):
                break
        placed.append(xy)
        colour = list(COLOURS.values())[int(rng.integers(len(COLOURS)))]
        yaw = float(rng.uniform(-math.pi, math.pi))
        if kind == "box":
            size, z = [s, s, s], s / 2
        elif kind == "brick":  # the task's brick: as long as the toy's size, half as wide and high
            size, z = [s, 0.5 * s, 0.5 * s], 0.25 * s
        elif kind == "cylinder":
            size, z = [s / 2, s], s / 2
        else:
            size, z = [s / 2], s / 2
        objects.append(
            (f"o{k}", "sphere" if kind == "sphere" else ("cylinder" if kind == "cylinder" else "box"), size, colour, [float(xy[0]), float(xy[1]), z], yaw)
        )
    return objects, bin_xy


def record(n: int, seed: int, path: Path) -> None:
    from groundling.plugins.actuators.simarm.scene import ObjectSpec
    from groundling.plugins.actuators.simarm.session import SimSession

    arrays: dict[str, np.ndarray] = {}
    log(f"recording {n} frames from the simulator into {path}")
    with SimSession(seed=seed) as sim:
        if not sim.arm.tuck(timeout=90):
            log("the arm did not report tucked; going on (segmentation excludes it if it is in view)")
        for k in range(n):
            objects, bin_xy = layout(seed + k)
            ids = [o["id"] for o in sim.world.list() if o["id"].startswith(("o", "bin_"))]
            if ids:
                sim.world.remove(*ids)
            grey = [0.35, 0.35, 0.38, 1.0]
            (iw, il), (t, hgt) = BIN_INNER, BIN_WALL
            bx, by = float(bin_xy[0]), float(bin_xy[1])
            walls = [
                ObjectSpec("bin_floor", "box", [iw + 2 * t, il + 2 * t, 0.004], grey, 0.0, [bx, by, 0.002]),
                ObjectSpec("bin_n", "box", [iw + 2 * t, t, hgt], grey, 0.0, [bx, by + (il + t) / 2, hgt / 2]),
                ObjectSpec("bin_s", "box", [iw + 2 * t, t, hgt], grey, 0.0, [bx, by - (il + t) / 2, hgt / 2]),
                ObjectSpec("bin_e", "box", [t, il, hgt], grey, 0.0, [bx + (iw + t) / 2, by, hgt / 2]),
                ObjectSpec("bin_w", "box", [t, il, hgt], grey, 0.0, [bx - (iw + t) / 2, by, hgt / 2]),
            ]
            specs = [
                ObjectSpec(i, shape, size, [*rgb, 1.0], 0.05, xyz, [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
                for i, shape, size, rgb, xyz, yaw in objects
            ]
            sim.world.spawn(*walls, *specs)
            time.sleep(0.5)  # let them settle
            frame = sim.arm.request_frame("shoulder", timeout=30)
            truth = {o["id"]: o for o in sim.world.list()}
            xy = np.array([truth[i]["position"][:2] if "position" in truth.get(i, {}) else xyz[:2] for i, _, _, _, xyz, _ in objects])
            arrays[f"rgb_{k}"], arrays[f"depth_{k}"] = frame.rgb, frame.depth
            arrays[f"camera_{k}"] = np.array([frame.fx, frame.fy, frame.cx, frame.cy, *frame.pose])
            arrays[f"truth_{k}"] = xy
            arrays[f"bin_{k}"] = bin_xy
            log(f"recorded layout {k}: {len(objects)} objects")
    path.parent.mkdir(parents=True, exist_ok=True)
    write_npz(path, {"count": np.array(n), **arrays}, compressed=True)  # atomic: an interrupted run leaves no half file


def load(path: Path):
    data = np.load(path, allow_pickle=False)
    out = []
    for k in range(int(data["count"])):
        rgb, depth, camera = data[f"rgb_{k}"], data[f"depth_{k}"], data[f"camera_{k}"]
        frame = RGBDFrame(float(k), "shoulder", rgb.shape[1], rgb.shape[0], *map(float, camera[:4]), [float(v) for v in camera[4:]], rgb, depth, seq=k)
        out.append((frame, data[f"truth_{k}"], data[f"bin_{k}"]))
    return out


def baseline_pass(frame: RGBDFrame) -> int:
    lab = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2Lab)
    depth = cv2.medianBlur(np.nan_to_num(frame.depth, nan=0.0).astype(np.float32), 5)
    mask = (depth > 0) & (depth < float(np.median(depth)))
    count, _, _, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    return count + int(lab[0, 0, 0])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--fresh", action="store_true", help="record the frames again")
    args = parser.parse_args()
    key = hashlib.sha1(f"{args.frames}:{args.seed}:v2".encode()).hexdigest()[:12]
    path = CACHE / f"frames-{key}.npz"
    if args.fresh or not path.exists():
        record(args.frames, args.seed, path)
    else:
        log(f"using cached frames {path}")
    shots = load(path)

    found = total = spurious = 0
    errors: list[float] = []
    bin_errors: list[float] = []
    for frame, truth, bin_xy in shots:
        result = segment_frame(frame)
        if not result.ok:
            log(f"frame {frame.seq}: {result}")
            total += len(truth)
            continue
        centres = np.array([s.centroid[:2] for s in result.segments]).reshape(-1, 2)
        distance = np.linalg.norm(centres[None, :, :] - truth[:, None, :], axis=2) if len(centres) else np.full((len(truth), 0), np.inf)
        near = distance < 0.010
        found += int((near.sum(axis=1) == 1).sum())
        total += len(truth)
        spurious += int((~near.any(axis=0)).sum()) if len(centres) else 0
        errors.extend(distance.min(axis=1)[near.any(axis=1)].tolist() if distance.shape[1] else [])
        if result.bin is not None:
            bin_errors.append(float(np.linalg.norm(result.bin.centre[:2] - bin_xy)))
        log(
            f"frame {frame.seq}: {len(result.segments)} segments for {len(truth)} objects, bin "
            f"{'found' if result.bin is not None else 'missed'}, excluded {result.excluded}"
        )

    segment_times, tracked_times, feature_times, baseline_times = [], [], [], []
    for _ in range(args.repeats):
        for frame, _, _ in shots:
            t0 = time.perf_counter()
            result = segment_frame(frame)
            t1 = time.perf_counter()
            segment_frame(frame, table_model=result.plane)
            t2 = time.perf_counter()
            for segment in result.segments:
                feature_vector(frame, segment)
            t3 = time.perf_counter()
            baseline_pass(frame)
            t4 = time.perf_counter()
            segment_times.append(t1 - t0)
            tracked_times.append(t2 - t1)
            feature_times.append(t3 - t2)
            baseline_times.append(t4 - t3)

    def ms(values: list[float]) -> float:
        return round(1000.0 * float(np.mean(values)), 2)

    out: dict[str, typing.Any] = {
        "hz": round(1000.0 / ms(segment_times), 1),
        "baseline_hz": round(1000.0 / ms(baseline_times), 1),
        "segment_ms": ms(segment_times),
        "p95_ms": round(1000.0 * float(np.percentile(segment_times, 95)), 2),
        "tracked_ms": ms(tracked_times),
        "features_ms": ms(feature_times),
        "baseline_ms": ms(baseline_times),
        "frames": len(shots),
        "objects": total,
        "found": found,
        "spurious": spurious,
        "centroid_error_mm": {
            "mean": round(1000 * float(np.mean(errors)), 2) if errors else None,
            "max": round(1000 * float(np.max(errors)), 2) if errors else None,
        },
        "bin_found": len(bin_errors),
        "bin_error_mm": round(1000 * max(bin_errors), 1) if bin_errors else None,
    }
    out["targets_met"] = bool(out["hz"] >= HZ_TARGET and found == total and spurious == 0)
    log(
        f"{out['hz']} Hz segmenting ({out['segment_ms']} ms, {out['tracked_ms']} ms with the plane tracked, "
        f"features {out['features_ms']} ms/frame); plain cv2 pass {out['baseline_ms']} ms"
    )
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
