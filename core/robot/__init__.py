"""The learner's model of and client to the robot: kinematics, frames and the bus client of the arm driver."""
