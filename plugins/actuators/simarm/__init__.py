"""The simulated arm driver (pybullet): physics, cameras with a sensor model, and the world side."""
