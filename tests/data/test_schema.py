"""Episode.validate: names, dtypes, shapes, lengths and attrs."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.data.schema import ARRAY_NAMES, Episode
from causalnav.data.synthetic import make_synthetic_episode
from causalnav.errors import DataError


def test_synthetic_episode_is_valid_and_has_length() -> None:
    ep = make_synthetic_episode(length=30, image_size=16, seed=1).validate()
    assert ep.length == 30
    assert ep.image_size == (16, 16)
    assert set(ep.arrays) == set(ARRAY_NAMES)


def test_missing_array_is_named() -> None:
    ep = make_synthetic_episode(length=10, image_size=8)
    del ep.arrays["velocity"]
    with pytest.raises(DataError, match="missing \\['velocity'\\]"):
        ep.validate()


def test_wrong_dtype_is_named() -> None:
    ep = make_synthetic_episode(length=10, image_size=8)
    ep.arrays["command"] = ep.arrays["command"].astype(np.float64)
    with pytest.raises(DataError, match="'command' has dtype float64; expected float32"):
        ep.validate()


def test_inconsistent_length_is_named() -> None:
    ep = make_synthetic_episode(length=10, image_size=8)
    ep.arrays["phase"] = ep.arrays["phase"][:9]
    with pytest.raises(DataError, match="'phase' has 9 records"):
        ep.validate()


def test_wrong_trailing_shape_is_named() -> None:
    ep = make_synthetic_episode(length=10, image_size=8)
    ep.arrays["quaternion"] = np.zeros((10, 3))
    with pytest.raises(DataError, match="'quaternion' has shape \\(10, 3\\); axis 1 must be 4"):
        ep.validate()


def test_attrs_required_and_consistent_with_images() -> None:
    ep = make_synthetic_episode(length=10, image_size=8)
    ep.attrs["image_size"] = 16
    with pytest.raises(DataError, match="image_size=16 does not match the images' 8x8"):
        ep.validate()
    del ep.attrs["env_id"]
    with pytest.raises(DataError, match="lack \\['env_id'\\]"):
        ep.validate()


def test_attrs_must_be_json() -> None:
    ep = make_synthetic_episode(length=10, image_size=8)
    ep.attrs["world"] = np.zeros(3)
    with pytest.raises(DataError, match="JSON"):
        Episode(arrays=ep.arrays, attrs=ep.attrs).validate()
