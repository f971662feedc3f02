"""The navigator: a robot on a topological map that it discovers while it moves.

``maps`` holds the map itself (nodes on an integer grid, edges between grid
neighbours) and its YAML format; ``robot`` the robot that stands on one node,
sees only that node and its neighbours and moves or turns one action at a time;
``generator`` builds large seeded maps for tests and benchmarks. RCL programs
run against a :class:`~groundling.plugins.actuators.navigator.robot.Robot`,
never against the map.
"""
