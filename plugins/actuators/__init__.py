"""Actuator plugins: what moves the robot (the arm client, the simulated arm driver)."""
