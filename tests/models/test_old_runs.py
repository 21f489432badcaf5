"""Run folders written before the "head" -> "cell" rename still load: their model config holds
the cell settings under ``"head"``, and the weights' names (state-dict keys) did not change."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from causalnav.models import MODEL_NAMES, ModelConfig, build_model
from causalnav.models.config import upgrade_model_dict
from causalnav.models.run import CKPT_KEY, POLICY_PREFIX, policy_from_checkpoint, read_checkpoint

SIZE = 64


def _old_model_config(config: ModelConfig) -> dict[str, object]:
    """``config.to_dict()`` as causalnav wrote it before the rename (and before the readout)."""
    d = config.to_dict()
    d["head"] = d.pop("cell")
    assert d.pop("readout") == "flatten"
    return d


@pytest.mark.parametrize("name", ["ncp", "lstm", "cnn"])
def test_a_checkpoint_written_with_the_old_names_loads_the_same_policy(name: str, tmp_path: Path) -> None:
    torch.manual_seed(0)
    policy = build_model(name, SIZE, feature_dim=16) if name != "cnn" else build_model(name, SIZE)
    path = tmp_path / "best.ckpt"
    torch.save({"state_dict": {POLICY_PREFIX + k: v for k, v in policy.state_dict().items()},
                CKPT_KEY: {"model": name, "model_config": _old_model_config(policy.config)}}, path)
    loaded = policy_from_checkpoint(read_checkpoint(path)).eval()
    assert loaded.config == policy.config
    images = torch.rand(1, 3, 3, SIZE, SIZE)
    with torch.no_grad():
        assert torch.equal(loaded(images)[0], policy.eval()(images)[0])


def test_old_and_new_model_dicts_are_the_same_config() -> None:
    config = build_model("odernn", SIZE, solver="rk4").config
    old = _old_model_config(config)
    assert "cell" not in old and ModelConfig.from_dict(old) == config
    assert upgrade_model_dict(old) == config.to_dict()
    assert upgrade_model_dict(config.to_dict()) == config.to_dict()


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_the_weights_keep_the_names_checkpoints_on_disk_hold(name: str) -> None:
    """Module attributes are part of the on-disk format: conv head, projection, runner's cell."""
    keys = build_model(name, SIZE).state_dict().keys()
    prefixes = {k.split(".")[0] for k in keys}
    assert prefixes == ({"conv", "runner"} if name == "cnn" else {"conv", "features", "runner"})
    assert {k for k in keys if k.startswith("conv.")} == {
        f"conv.layers.{i}.{p}" for i in (0, 2, 4, 6) for p in ("weight", "bias")}
    assert all(k.startswith("runner.cell.") for k in keys if k.startswith("runner"))
