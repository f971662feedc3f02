"""Perception plugins: what the robot makes of its camera frames (the chessboard and its pieces, the tabletop)."""
