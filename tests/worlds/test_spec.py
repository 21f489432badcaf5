"""WorldSpec validation, round trip and the registry's error messages."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.worlds import WORLD_IDS, WORLD_KINDS, WorldSpec, build_world, kind_for_id


def test_both_kinds_are_registered_with_versioned_ids() -> None:
    assert {"forest", "neighborhood"} <= set(WORLD_KINDS)
    assert kind_for_id("Forest-v0") == "forest"
    assert kind_for_id("Neighborhood-v0") == "neighborhood"
    assert kind_for_id("Forest-v1") == "forest" and kind_for_id("Neighborhood-v1") == "neighborhood"
    assert set(WORLD_IDS.values()) <= set(WORLD_KINDS)


def test_round_trip_through_json() -> None:
    spec = WorldSpec("forest", seed=11, size=150.0, density=0.7, texture_size=128)
    d = spec.to_dict()
    assert d == {"kind": "forest", "seed": 11, "size": 150.0, "density": 0.7, "texture_size": 128,
                 "tile_size": None}
    assert WorldSpec.from_dict(json.loads(json.dumps(d))) == spec
    tiled = WorldSpec("forest", seed=11, tile_size=np.float32(20.0))
    assert tiled.to_dict()["tile_size"] == 20.0 and type(tiled.to_dict()["tile_size"]) is float
    assert WorldSpec.from_dict(json.loads(json.dumps(tiled.to_dict()))) == tiled


def test_a_dict_stored_before_tiles_reads_as_whole_map_meshes() -> None:
    old = {"kind": "forest", "seed": 11, "size": 150.0, "density": 0.7, "texture_size": 128}
    assert WorldSpec.from_dict(old).tile_size is None


def test_numpy_numbers_are_accepted_and_stored_as_python_numbers() -> None:
    spec = WorldSpec("neighborhood", seed=np.int64(4), size=np.float32(130.0), texture_size=np.int32(64))
    assert type(spec.seed) is int and type(spec.size) is float and type(spec.texture_size) is int
    assert json.loads(json.dumps(spec.to_dict()))["seed"] == 4


def test_default_world_is_at_least_120_m() -> None:
    spec = WorldSpec("forest", seed=0)
    assert spec.size >= 120.0


def test_unknown_kind_lists_known_kinds() -> None:
    with pytest.raises(ConfigError, match=r"unknown world kind 'jungle'.*forest.*neighborhood"):
        WorldSpec("jungle", seed=0)
    with pytest.raises(ConfigError, match="Forest-v0"):
        kind_for_id("Desert-v0")


@pytest.mark.parametrize("size", [119.9, 0.0, -5.0, math.nan, math.inf, 5000.0, "big"])
def test_bad_size_is_rejected(size: object) -> None:
    with pytest.raises(ConfigError, match="world size"):
        WorldSpec("forest", seed=0, size=size)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3", 2**64])
def test_bad_seed_is_rejected(seed: object) -> None:
    with pytest.raises(ConfigError, match="seed"):
        WorldSpec("forest", seed=seed)  # type: ignore[arg-type]


@pytest.mark.parametrize("density", [0.0, -1.0, math.nan, 3.5, None])
def test_nonsensical_density_is_rejected(density: object) -> None:
    with pytest.raises(ConfigError, match=r"density must be in \(0, 3\]"):
        WorldSpec("forest", seed=0, density=density)  # type: ignore[arg-type]


def test_bad_texture_size_and_dict_keys_are_rejected() -> None:
    with pytest.raises(ConfigError, match="texture_size must be one of"):
        WorldSpec("forest", seed=0, texture_size=100)
    with pytest.raises(ConfigError, match=r"unknown WorldSpec field\(s\) \['colour'\]"):
        WorldSpec.from_dict({"kind": "forest", "seed": 0, "colour": "red"})
    with pytest.raises(ConfigError, match="needs 'kind' and 'seed'"):
        WorldSpec.from_dict({"kind": "forest"})


@pytest.mark.parametrize(("kind", "ratio"), [("forest", 2.0), ("neighborhood", 1.15)])
def test_density_scales_the_number_of_obstacles(kind: str, ratio: float) -> None:
    sparse = build_world(WorldSpec(kind, seed=2, size=120.0, density=0.5, texture_size=64))
    dense = build_world(WorldSpec(kind, seed=2, size=120.0, density=1.5, texture_size=64))
    assert len(dense.obstacles) > ratio * len(sparse.obstacles)
    assert dense.n_triangles > sparse.n_triangles
