"""groundling: a plugin-based agent framework for language-grounded robots.

A runtime discovers parser, perception, actuator and dialogue plugins through
Python entry points (:mod:`groundling.plugin_manager`; built-in plugins live in :mod:`groundling.plugins`), runs tasks written as YAML
behaviour trees on py_trees (:mod:`groundling.trees`) and moves data over
eclipse-zenoh (:mod:`groundling.bus`).

Plugin authors need only two names from here:

* :data:`hookimpl` marks a function of a plugin module as a hook implementation;
* :mod:`groundling.hookspecs` documents every hook a plugin may implement.
"""

from groundling.hookspecs import hookimpl, hookspec

__version__ = "0.1.0"

__all__ = ["__version__", "hookimpl", "hookspec"]
