"""Drawing a map and the path a program took, as a PNG (for ``groundling rcl run --show``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from groundling.plugins.actuators.navigator.maps import Map

CELL = 36
COLOURS = {"room": (90, 170, 90), "hall": (200, 200, 200), "junction": (70, 140, 230)}  # BGR


def draw(world: Map, path: list[str], out: Path, title: str = "") -> None:
    """Nodes as squares coloured by type, edges as lines, the path in red from a green start."""
    xs = [n.at[0] for n in world.nodes.values()]
    ys = [n.at[1] for n in world.nodes.values()]
    x0, y1 = min(xs), max(ys)
    width, height = (max(xs) - x0 + 2) * CELL, (y1 - min(ys) + 2) * CELL + 24
    image = np.full((height, width, 3), 255, np.uint8)

    def centre(node_id: str) -> tuple[int, int]:
        x, y = world.nodes[node_id].at
        return int((x - x0 + 1) * CELL), int((y1 - y + 1) * CELL + 24)  # +y is north: up the image

    for a, b in world.edges:
        cv2.line(image, centre(a), centre(b), (150, 150, 150), 3)
    half = CELL // 3
    for node in world.nodes.values():
        cx, cy = centre(node.id)
        cv2.rectangle(image, (cx - half, cy - half), (cx + half, cy + half), COLOURS.get(node.type, (0, 0, 0)), -1)
    if path:
        points = np.array([centre(n) for n in path], np.int32)
        cv2.polylines(image, [points], False, (40, 40, 220), 3)
        cv2.circle(image, centre(path[0]), half, (40, 180, 40), 3)
        cv2.circle(image, centre(path[-1]), half, (40, 40, 220), 3)
    cv2.putText(image, title or world.name, (6, 17), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    if not cv2.imwrite(str(out), image):
        raise OSError(f"cannot write {out}")
