"""Dialogue plugins: how the robot talks to people and hears back."""
