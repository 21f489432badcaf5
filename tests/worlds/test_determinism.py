"""The same spec gives the same compiled world byte for byte; other seeds give other worlds."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from causalnav.worlds import World, WorldSpec, build_world

ARRAYS = ("geom_type", "geom_pos", "geom_size", "geom_quat", "mesh_vert", "mesh_face",
          "mesh_texcoord", "tex_data", "light_dir", "light_diffuse", "mat_texrepeat")


def _arrays(kind: str, seed: int, compile_world: Callable[..., mujoco.MjModel]
            ) -> dict[str, np.ndarray]:
    model = compile_world(build_world(WorldSpec(kind, seed=seed, size=120.0, texture_size=64)))
    return {name: np.array(getattr(model, name)) for name in ARRAYS}


@pytest.mark.parametrize("kind", ["forest", "neighborhood"])
def test_same_spec_same_compiled_arrays(kind: str, compile_world: Callable[..., mujoco.MjModel]
                                        ) -> None:
    a, b = _arrays(kind, 5, compile_world), _arrays(kind, 5, compile_world)
    for name in ARRAYS:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape, name
        assert a[name].tobytes() == b[name].tobytes(), name


@pytest.mark.parametrize("kind", ["forest", "neighborhood"])
def test_different_seeds_differ(kind: str, compile_world: Callable[..., mujoco.MjModel]) -> None:
    a, b = _arrays(kind, 5, compile_world), _arrays(kind, 6, compile_world)
    for name in ("geom_pos", "mesh_vert", "tex_data", "light_dir"):
        assert a[name].shape != b[name].shape or not np.array_equal(a[name], b[name]), name


def test_world_covers_at_least_120_m(world: World) -> None:
    xmin, xmax, ymin, ymax = world.bounds
    assert xmax - xmin >= 120.0 and ymax - ymin >= 120.0
    lo, hi = world.obstacles.aabb()
    # obstacles spread over the whole area, not a corner of it
    assert lo[:, 0].min() < xmin + 10 and hi[:, 0].max() > xmax - 10
    assert lo[:, 1].min() < ymin + 10 and hi[:, 1].max() > ymax - 10


_DIGEST = """
import hashlib, causalnav, mujoco, numpy as np
from causalnav.worlds import WorldSpec, build_world
h = hashlib.sha256()
for kind in ("forest", "neighborhood"):
    spec = mujoco.MjSpec()
    build_world(WorldSpec(kind, 9, size=120.0, texture_size=64)).add_to(spec)
    model = spec.compile()
    for name in ARRAYS:
        h.update(np.ascontiguousarray(getattr(model, name)).tobytes())
print(h.hexdigest())
"""


@pytest.mark.slow
def test_same_world_in_fresh_processes_with_other_hash_seeds() -> None:
    code = f"ARRAYS = {ARRAYS!r}\n{_DIGEST}"
    digests = set()
    for hash_seed in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, check=False, timeout=120)
        assert out.returncode == 0, out.stderr
        digests.add(out.stdout.strip())
    assert len(digests) == 1
