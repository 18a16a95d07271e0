"""mjswarm: a MuJoCo-based, physics-faithful simulator of cooperative robot/sensor swarms,
implementing Akın (2005), *Fault tolerant deployment, search, and task cooperative control of
robot/sensor networks*."""

import os as _os

# Offscreen rendering goes through Mesa EGL on machines without a display (README.md). This
# must be set before mujoco (or dm_control) is first imported; a user's choice wins.
_os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
