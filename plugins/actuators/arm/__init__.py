"""The learner-side arm: the Arm client over the bus, its kinematics and its tree behaviours."""
