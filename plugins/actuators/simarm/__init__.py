"""The simulated arm driver (pybullet): physics, cameras with a sensor model, and the world side.

pybullet's C library prints a "pybullet build time" banner when it is first
imported; that line would break the contract that a command's errors are one
line and its JSON the last line of standard output. The package imports it
once here with the process's standard output and error pointed at /dev/null,
so every later ``import pybullet`` is silent.
"""

from __future__ import annotations

import importlib
import os
import sys


def _import_pybullet_quietly() -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        importlib.import_module("pybullet")  # for its side effect: the banner goes to /dev/null
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


_import_pybullet_quietly()
