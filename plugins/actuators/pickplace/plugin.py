"""The actuators/pickplace plugin (hooks are added as its parts land)."""

from __future__ import annotations
