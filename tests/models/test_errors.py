"""Bad input gives ConfigError messages a user can act on."""

from __future__ import annotations

import pytest
import torch

from causalnav.errors import ConfigError
from causalnav.models import ModelConfig, build_model


def test_unknown_model_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown model 'gru'.*cnn.*lstm"):
        build_model("gru")


def test_unknown_setting_lists_the_allowed_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown setting.*'colour'.*allowed.*units"):
        build_model("lstm", 64, colour="red")


def test_wrong_image_size_names_expected_and_got() -> None:
    policy = build_model("lstm", 64)
    with pytest.raises(ConfigError, match=r"\(3, 64, 64\).*\(3, 128, 128\)"):
        policy(torch.rand(1, 2, 3, 128, 128))


def test_wrong_rank_is_a_config_error() -> None:
    policy = build_model("cnn", 64)
    with pytest.raises(ConfigError, match="5-D"):
        policy(torch.rand(2, 3, 64, 64))
    with pytest.raises(ConfigError, match="4-D"):
        policy.step(torch.rand(1, 2, 3, 64, 64))


def test_bad_state_and_dt_shapes() -> None:
    policy = build_model("lstm", 64)
    with pytest.raises(ConfigError, match="state must be"):
        policy(torch.rand(2, 3, 3, 64, 64), torch.zeros(2, 5))
    with pytest.raises(ConfigError, match="dt must have shape"):
        policy(torch.rand(2, 3, 3, 64, 64), None, torch.ones(2, 4))
    with pytest.raises(ConfigError, match="dt must be > 0"):
        policy(torch.rand(2, 3, 3, 64, 64), None, -1.0)


def test_bad_config_values() -> None:
    with pytest.raises(ConfigError, match="feature_dropout"):
        ModelConfig("lstm", 64, feature_dropout=1.5)
    with pytest.raises(ConfigError, match="too small"):
        build_model("lstm", 20)
    with pytest.raises(ConfigError, match="units"):
        build_model("lstm", 64, units=0)
    with pytest.raises(ConfigError, match="name"):
        ModelConfig.from_dict({"image_size": 64})
