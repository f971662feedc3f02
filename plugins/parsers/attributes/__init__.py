"""Attribute descriptions ("the red cubes", "all but the green ones") parsed into logical forms over object attributes."""
