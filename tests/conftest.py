"""Shared test setup: headless rendering, few threads (CI has 2 cores), deterministic torch."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
