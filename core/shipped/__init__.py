"""Resources shipped with groundling (task trees); see :mod:`groundling.resources`."""
