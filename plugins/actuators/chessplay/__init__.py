"""The chess-playing robot: engines, move plans, manipulation, game behaviours."""
