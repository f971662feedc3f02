"""The SAIL route-instruction corpus's world: its mazes as navigator maps (:mod:`.maps`) and its examples (:mod:`.corpus`)."""
