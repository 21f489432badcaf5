"""The keypoint head's fused kernel gives the PyTorch ops' keypoints and gradients, and a kernel
that cannot be built leaves the head on the PyTorch ops with one warning, training on."""

from __future__ import annotations

import copy
import warnings

import pytest
import torch

from causalnav.models import build_model, keypoint_kernel
from causalnav.models.conv_head import KeypointHead

SIZE = 64


def _pair(seed: int) -> tuple[KeypointHead, KeypointHead]:
    torch.manual_seed(seed)
    fused = KeypointHead(SIZE)
    with torch.no_grad():  # a sharper softmax than the initial one, as after training
        fused.log_temperature.fill_(float(torch.log(torch.tensor(40.0))))
    eager = copy.deepcopy(fused)
    eager.fused = False
    return fused, eager


def test_the_kernel_builds_here() -> None:
    """This machine has a C++ compiler (setup.sh installs one): the fused path is the one tested."""
    assert keypoint_kernel.kernel_available()


@pytest.mark.parametrize(("batch", "threads"), [(1, 1), (5, 2), (33, 2)])
def test_fused_head_gives_the_eager_outputs_and_gradients(batch: int, threads: int) -> None:
    """Against the PyTorch ops in float32, and both against them in float64 (the kernel sums in
    double: it is the closer of the two)."""
    fused, eager = _pair(batch)
    exact = copy.deepcopy(eager).double()
    images = torch.rand(batch, 3, SIZE, SIZE)
    images[:, :, 10:14, 40:44] = torch.tensor([1.0, 0.0, 0.0])[:, None, None]  # a peak to find
    weights = torch.randn(batch, 16, 2)
    saved = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        out_f, out_e, out_x = fused(images), eager(images), exact(images.double())
        (out_f * weights).sum().backward()
        (out_e * weights).sum().backward()
        (out_x * weights.double()).sum().backward()
    finally:
        torch.set_num_threads(saved)
    assert out_f.shape == (batch, 16, 2)
    torch.testing.assert_close(out_f, out_e, rtol=0, atol=3e-5)
    torch.testing.assert_close(out_f.double(), out_x, rtol=0, atol=5e-6)
    for (name, p_f), p_e, p_x in zip(fused.named_parameters(), eager.parameters(), exact.parameters(),
                                     strict=True):
        assert p_f.grad is not None and p_e.grad is not None and p_x.grad is not None, name
        scale = p_x.grad.abs().max().item()
        assert scale > 0, name
        torch.testing.assert_close(p_f.grad, p_e.grad, rtol=0, atol=1e-3 * scale, msg=name)
        torch.testing.assert_close(p_f.grad.double(), p_x.grad, rtol=0, atol=5e-5 * scale, msg=name)


def test_the_gradient_flows_through_the_kernel_to_the_images_and_matches_eager() -> None:
    fused, eager = _pair(7)
    images = torch.rand(3, 3, SIZE, SIZE)
    grads = []
    for head in (fused, eager):
        x = images.clone().requires_grad_()
        head(x)[..., 0].sum().backward()
        grads.append(x.grad)
    torch.testing.assert_close(grads[0], grads[1], rtol=0, atol=1e-4 * grads[1].abs().max().item())


def test_the_fused_result_does_not_depend_on_the_thread_count() -> None:
    fused, _ = _pair(3)
    images = torch.rand(8, 3, SIZE, SIZE)
    saved, outs = torch.get_num_threads(), []
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            fused.zero_grad()
            out = fused(images)
            out.sum().backward()
            outs.append((out.detach(), fused.log_temperature.grad.clone()))
    finally:
        torch.set_num_threads(saved)
    assert torch.equal(outs[0][0], outs[1][0]) and torch.equal(outs[0][1], outs[1][1])


def test_other_inputs_take_the_pytorch_ops() -> None:
    """float64 (or a GPU tensor) is not fused: the head still runs, in PyTorch ops."""
    fused, eager = _pair(1)
    images = torch.rand(2, 3, SIZE, SIZE, dtype=torch.float64)
    torch.testing.assert_close(fused.double()(images), eager.double()(images), rtol=0, atol=0)


def test_a_kernel_that_cannot_be_built_falls_back_with_one_warning(
        monkeypatch: pytest.MonkeyPatch, tmp_path: object) -> None:
    """No compiler (CXX names none, a fresh cache): one RuntimeWarning, then a keypoint model
    trains on the PyTorch ops, step after step, and gives the eager results."""
    monkeypatch.setattr(keypoint_kernel._NATIVE, "_library", None)
    monkeypatch.setattr(keypoint_kernel._NATIVE, "_load_error", None)
    monkeypatch.setenv("CAUSALNAV_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CXX", str(tmp_path) + "/no-such-compiler")
    torch.manual_seed(0)
    policy = build_model("cnn", SIZE, readout="keypoints")
    reference = copy.deepcopy(policy)
    reference.conv.fused = False
    optimiser = torch.optim.Adam(policy.parameters(), lr=1e-3)
    frames = torch.rand(2, 3, 3, SIZE, SIZE)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(3):
            optimiser.zero_grad()
            directions, _ = policy(frames)
            directions.square().mean().backward()
            optimiser.step()
    ours = [w for w in caught if "fused keypoint kernel unavailable" in str(w.message)]
    assert len(ours) == 1 and ours[0].category is RuntimeWarning
    assert "no-such-compiler" in str(ours[0].message)
    assert not keypoint_kernel.kernel_available()
    with torch.no_grad():  # after the failed build the head computes what the eager head does
        policy.load_state_dict(reference.state_dict())
        policy.eval()  # no dropout
        reference.eval()
        torch.testing.assert_close(policy(frames)[0], reference(frames)[0], rtol=0, atol=0)
