"""causalnav: causal navigation by continuous-time neural networks, on an embedded MuJoCo simulator.

Importing the package selects MuJoCo's headless EGL backend unless ``MUJOCO_GL`` is already set
(the default GLFW backend needs a display). Set ``MUJOCO_GL=osmesa`` where EGL is not available.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import causalnav.sim.registry  # noqa: F401  registers causalnav/Forest-v0 and causalnav/Neighborhood-v0
from causalnav._version import __version__, code_version

__all__ = ["__version__", "code_version"]
