"""Every registered model: shapes, sequence == steps, config round trip, parameter counts."""

from __future__ import annotations

import json

import pytest
import torch

from causalnav.models import MODEL_NAMES, ModelConfig, build_model, model_from_config

SIZE = 64


@pytest.fixture(params=MODEL_NAMES)
def policy(request: pytest.FixtureRequest):
    torch.manual_seed(0)
    return build_model(request.param, image_size=SIZE).eval()


def test_every_paper_family_is_registered() -> None:
    assert {"ncp", "lstm", "odernn", "ctgru", "cnn", "cfc", "wired-cfc"} <= set(MODEL_NAMES)


def test_sequence_equals_steps(policy) -> None:
    torch.manual_seed(1)
    b, t = 2, 6
    images = torch.rand(b, t, 3, SIZE, SIZE)
    dt = 0.5 + torch.rand(b, t)
    with torch.no_grad():
        seq, h_seq = policy(images, None, dt)
        h = policy.initial_state(b)
        steps = []
        for i in range(t):
            y, h = policy.step(images[:, i], h, dt[:, i])
            steps.append(y)
    assert seq.shape == (b, t, 3)
    assert h_seq.shape == (b, policy.state_size)
    # float32: the conv head sees a batch of b*t frames in one call and b per step, whose
    # summation orders differ (~1e-6, grown a little by the ODE solvers); a real mismatch is ~1e-1
    torch.testing.assert_close(torch.stack(steps, 1), seq, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(h, h_seq, atol=1e-5, rtol=1e-5)


def test_state_carry_splits_a_sequence(policy) -> None:
    torch.manual_seed(2)
    images = torch.rand(2, 6, 3, SIZE, SIZE)
    with torch.no_grad():
        whole, _ = policy(images)
        first, h = policy(images[:, :3])
        second, _ = policy(images[:, 3:], h)
    torch.testing.assert_close(torch.cat([first, second], 1), whole, atol=1e-5, rtol=1e-5)


def test_outputs_depend_on_images_and_gradients_reach_the_conv_head(policy) -> None:
    policy.train()
    torch.manual_seed(3)
    images = torch.rand(2, 4, 3, SIZE, SIZE)
    y, _ = policy(images)
    y.pow(2).sum().backward()
    grad = policy.conv.convs[0].weight.grad
    assert grad is not None and grad.abs().sum() > 0
    policy.eval()
    with torch.no_grad():
        a, _ = policy(images)
        b, _ = policy(torch.rand_like(images))
    assert not torch.allclose(a, b)


def test_config_round_trip_rebuilds_the_same_architecture(policy) -> None:
    data = json.loads(json.dumps(policy.config.to_dict()))  # through JSON, as in checkpoints
    assert data["name"] == policy.config.name and data["image_size"] == SIZE
    again = ModelConfig.from_dict(data)
    assert again == policy.config
    rebuilt = model_from_config(data)
    rebuilt.load_state_dict(policy.state_dict())
    assert rebuilt.num_parameters() == policy.num_parameters()


def test_parameter_counts_are_printed(policy, capsys: pytest.CaptureFixture[str]) -> None:
    counts = policy.num_parameters()
    with capsys.disabled():
        print(f"\n{policy.config.name:>10} @ {SIZE}px parameters: {counts}")
    assert counts["conv"] == 16_168
    assert counts["total"] == sum(p.numel() for p in policy.parameters() if p.requires_grad)


def test_overrides_reach_the_head_and_survive_the_round_trip() -> None:
    policy = build_model("ncp", SIZE, ode_unfolds=3, feature_dim=16)
    assert policy.cell.ode_unfolds == 3 and policy.config.feature_dim == 16
    assert policy.cell.input_size == 16
    again = ModelConfig.from_dict(json.loads(json.dumps(policy.config.to_dict())))
    assert again.cell.ode_unfolds == 3 and again == policy.config
    cnn = build_model("cnn", SIZE, hidden=[100, 10], dropout=[0.1, 0.1])
    assert ModelConfig.from_dict(json.loads(json.dumps(cnn.config.to_dict()))) == cnn.config
    assert build_model("odernn", SIZE, solver="rk4").cell.config.solver == "rk4"
