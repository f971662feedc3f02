"""The attribute words of the tabletop task, in one place: every part (world, perception, language) uses these.

They are the shapes and colours of docs/formats.md's scene format. Order
matters only as the fixed order of classifier outputs and of features.
"""

from __future__ import annotations

__all__ = ["ATTRIBUTES", "COLORS", "SHAPES"]

SHAPES = ("cube", "cylinder", "triangle", "arch", "ball", "rectangle")
COLORS = ("red", "green", "blue", "yellow", "orange", "brown", "purple", "white")
ATTRIBUTES: dict[str, tuple[str, ...]] = {"color": COLORS, "shape": SHAPES}
