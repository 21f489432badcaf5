"""Model benchmarks: our fused LTC against ncps' LTC and fused ``nn.LSTM``, and the training
throughput of every registered family.

    python benchmarks/models.py               # table
    python benchmarks/models.py --json        # table, then one JSON line with the figures
    python benchmarks/models.py --quick       # fewer repeats (CI smoke run)

All timings are medians of repeats after a warm-up, with ``torch.set_num_threads(--threads)``
for every contender, and are reported as ratios against baselines measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable

import torch
from ncps.torch import LTC
from ncps.torch import LTCCell as NcpsLTCCell
from torch import nn

import causalnav  # noqa: F401  (sets MUJOCO_GL before anything imports mujoco)
from causalnav.models import MODEL_NAMES, build_model
from causalnav.models.cells.ltc import _PARAM_NAMES, LTCCell
from causalnav.models.cells.ncp import NCPConfig, make_wiring
from causalnav.models.runner import Cell

BATCH, STEPS, FEATURES = 8, 64, 64


def timed(fn: Callable[[], object], repeats: int, warmup: int = 2, budget_s: float = 20.0) -> float:
    """Median seconds of ``fn()`` over ``repeats`` runs (fewer, but >= 3, past ``budget_s``)."""
    return timed_many({"fn": fn}, repeats, warmup, budget_s)["fn"]


def timed_many(
    fns: dict[str, Callable[[], object]],
    repeats: int,
    warmup: int = 2,
    budget_s: float = 60.0,
    cpu: dict[str, float] | None = None,
) -> dict[str, float]:
    """Median wall seconds of each function, measured round-robin so that load from other
    processes on a shared machine hits every contender alike. If ``cpu`` is given it receives
    the median process CPU seconds too (steadier than wall time on a loaded machine when
    running on one thread)."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    wall: dict[str, list[float]] = {name: [] for name in fns}
    proc: dict[str, list[float]] = {name: [] for name in fns}
    start = time.perf_counter()
    for r in range(repeats):
        if r >= 3 and time.perf_counter() - start > budget_s:
            break
        for name, fn in fns.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()
            wall[name].append(time.perf_counter() - t0)
            proc[name].append(time.process_time() - c0)
    if cpu is not None:
        cpu.update({name: statistics.median(v) for name, v in proc.items()})
    return {name: statistics.median(v) for name, v in wall.items()}


class NcpsLTCStepCell(Cell):
    """ncps' ``LTCCell`` stepped in Python: the baseline inside a full policy."""

    def __init__(self, in_features: int) -> None:
        super().__init__()
        self.ltc = NcpsLTCCell(make_wiring(NCPConfig()), in_features, implicit_param_constraints=True)
        self.input_size, self.state_size, self.output_size = in_features, self.ltc.state_size, 3

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        return self.ltc(x, h, dt.unsqueeze(-1))


def recurrent_part(repeats: int) -> dict[str, float]:
    """fwd+bwd of the recurrent part alone on (8, 64, 64) inputs."""
    torch.manual_seed(0)
    x = torch.randn(BATCH, STEPS, FEATURES, requires_grad=True)
    ncps_ltc = LTC(FEATURES, make_wiring(NCPConfig()), batch_first=True)
    ours = LTCCell(make_wiring(NCPConfig()), FEATURES, backend="kernel")
    ours_torch = LTCCell(make_wiring(NCPConfig()), FEATURES, backend="torch")
    ours.load_ncps_state(ncps_ltc)
    ours_torch.load_ncps_state(ncps_ltc)
    lstm = nn.LSTM(FEATURES, 32, batch_first=True)
    h0, dt = torch.zeros(BATCH, 47), torch.ones(BATCH, STEPS)

    def run(step: Callable[[], torch.Tensor]) -> Callable[[], None]:
        def go() -> None:
            step().sum().backward()

        return go

    cpu: dict[str, float] = {}
    times = timed_many(
        {
            "ncps": run(lambda: ncps_ltc(x)[0]),
            "ours": run(lambda: ours.forward_sequence(x, h0, dt)[0]),
            "torch": run(lambda: ours_torch.forward_sequence(x, h0, dt)[0]),
            "lstm": run(lambda: lstm(x)[0]),
        },
        repeats,
        cpu=cpu,
    )
    t_ncps, t_ours, t_torch, t_lstm = (times[k] for k in ("ncps", "ours", "torch", "lstm"))

    # Agreement with ncps on shared parameters: outputs, final state and all gradients.
    weights = torch.randn(BATCH, STEPS, 3)
    y_ref, h_ref = ncps_ltc(x)
    y, h = ours.forward_sequence(x, h0, dt)
    g_ref = torch.autograd.grad((y_ref * weights).mean(), [ncps_ltc.rnn_cell._params[n] for n in _PARAM_NAMES] + [x])
    g_ours = torch.autograd.grad((y * weights).mean(), [getattr(ours, n) for n in _PARAM_NAMES] + [x])
    diff = max(
        (y - y_ref).abs().max().item(),
        (h - h_ref).abs().max().item(),
        *((a - b).abs().max().item() for a, b in zip(g_ref, g_ours, strict=True)),
    )

    # One flight step of the cell alone (batch 1, no grad).
    xs, hs, dts = torch.randn(1, FEATURES), torch.zeros(1, 47), torch.ones(1)
    with torch.no_grad():
        steps = timed_many(
            {"ours": lambda: ours(xs, hs, dts), "ncps": lambda: ncps_ltc.rnn_cell(xs, hs, 1.0)},
            repeats * 20,
            warmup=10,
        )
    t_step, t_step_ncps = steps["ours"], steps["ncps"]
    return {
        "ncps_ltc_ms": 1e3 * t_ncps,
        "ltc_ms": 1e3 * t_ours,
        "ltc_torch_backend_ms": 1e3 * t_torch,
        "fused_lstm_ms": 1e3 * t_lstm,
        "ltc_speedup_vs_ncps": t_ncps / t_ours,
        "ltc_torch_backend_speedup_vs_ncps": t_ncps / t_torch,
        "ltc_time_over_fused_lstm": t_ours / t_lstm,
        "ltc_max_abs_diff_vs_ncps": diff,
        "ltc_speedup_vs_ncps_cpu_time": cpu["ncps"] / cpu["ours"],
        "ltc_time_over_fused_lstm_cpu_time": cpu["ours"] / cpu["lstm"],
        "ltc_step_ms": 1e3 * t_step,
        "ncps_ltc_step_ms": 1e3 * t_step_ncps,
    }


def cosine_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return -nn.functional.cosine_similarity(pred, target, dim=-1).mean()


def training_step(name: str, image_size: int, swap_ncps: bool = False) -> Callable[[], None]:
    """One fwd+bwd+Adam step on a batch of 8 windows x 64 steps (cosine loss)."""
    torch.manual_seed(0)
    policy = build_model(name, image_size).train()
    if swap_ncps:
        policy.runner.cell = NcpsLTCStepCell(policy.config.feature_dim)
    opt = torch.optim.Adam(policy.parameters(), lr=5e-4, betas=(0.9, 0.999))
    images = torch.rand(BATCH, STEPS, 3, image_size, image_size)
    labels = nn.functional.normalize(torch.randn(BATCH, STEPS, 3), dim=-1)

    def step() -> None:
        opt.zero_grad(set_to_none=True)
        pred, _ = policy(images)
        cosine_loss(pred, labels).backward()
        opt.step()

    return step


def flight_step(name: str, image_size: int) -> Callable[[], object]:
    """One closed-loop step (one frame, batch 1, eval, no grad)."""
    policy = build_model(name, image_size).eval()
    image = torch.rand(1, 3, image_size, image_size)
    state = policy.initial_state(1)

    def step() -> object:
        with torch.no_grad():
            return policy.step(image, state)

    return step


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (default 1)")
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--models", default=",".join(MODEL_NAMES), help="comma-separated families")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    repeats = 5 if args.quick else 15

    figures: dict[str, float | int | str] = {"threads": args.threads, "image_size": args.image_size}
    figures.update(recurrent_part(repeats))
    print(f"Recurrent part alone, fwd+bwd, batch {BATCH} x {STEPS} steps, {FEATURES} inputs, "
          f"{args.threads} thread(s)")  # fmt: skip
    print(f"  {'ncps.torch.LTC (baseline)':<34}{figures['ncps_ltc_ms']:>9.2f} ms   1.0x")
    for label, key in (("our LTC, C++ kernel", "ltc_ms"), ("our LTC, PyTorch ops", "ltc_torch_backend_ms"),
                       ("fused nn.LSTM(32)", "fused_lstm_ms")):  # fmt: skip
        value = float(figures[key])
        print(f"  {label:<34}{value:>9.2f} ms {float(figures['ncps_ltc_ms']) / value:>6.1f}x")
    print(f"  our LTC / fused LSTM time: {figures['ltc_time_over_fused_lstm']:.2f}x; "
          f"max |ours - ncps| (outputs, grads): {figures['ltc_max_abs_diff_vs_ncps']:.2e}")  # fmt: skip
    print(f"  by process CPU time: {figures['ltc_speedup_vs_ncps_cpu_time']:.1f}x faster than "
          f"ncps, {figures['ltc_time_over_fused_lstm_cpu_time']:.2f}x fused LSTM")  # fmt: skip
    print(f"  one flight step of the cell: ours {figures['ltc_step_ms']:.3f} ms, "
          f"ncps {figures['ncps_ltc_step_ms']:.3f} ms")  # fmt: skip

    size = args.image_size
    names = [n for n in args.models.split(",") if n]
    steps = {"ncps-ltc": training_step("ncp", size, swap_ncps=True)}
    steps.update({name: training_step(name, size) for name in names})
    train_cpu: dict[str, float] = {}
    train = timed_many(steps, 3 if args.quick else 7, warmup=1, budget_s=120.0, cpu=train_cpu)
    flight = timed_many({n: flight_step(n, size) for n in names}, repeats * 4, warmup=5)
    figures["ncps_policy_windows_per_s"] = BATCH / train["ncps-ltc"]
    print(f"\nTraining step (fwd+bwd+Adam), batch {BATCH} x {STEPS} at {size}x{size} "
          f"(wall and process-CPU medians)")  # fmt: skip
    print(f"  {'family':<26}{'wall ms':>10}{'cpu ms':>10}{'windows/s':>11}{'flight step ms':>16}")
    base = train["ncps-ltc"]
    print(f"  {'ncp with ncps LTC (base)':<26}{1e3 * base:>10.1f}"
          f"{1e3 * train_cpu['ncps-ltc']:>10.1f}{BATCH / base:>11.1f}")  # fmt: skip
    for name in names:
        figures[f"{name}_windows_per_s"] = BATCH / train[name]
        figures[f"{name}_windows_per_cpu_s"] = BATCH / train_cpu[name]
        figures[f"{name}_flight_step_ms"] = 1e3 * flight[name]
        print(f"  {name:<26}{1e3 * train[name]:>10.1f}{1e3 * train_cpu[name]:>10.1f}"
              f"{BATCH / train[name]:>11.1f}{1e3 * flight[name]:>16.3f}")  # fmt: skip
    if "ncp" in train:
        figures["ncp_policy_speedup_vs_ncps"] = base / train["ncp"]
        figures["ncp_policy_speedup_vs_ncps_cpu_time"] = train_cpu["ncps-ltc"] / train_cpu["ncp"]
        print(f"  full ncp policy with our LTC vs ncps LTC: "
              f"{figures['ncp_policy_speedup_vs_ncps']:.1f}x faster")  # fmt: skip
    if args.json:
        print(json.dumps({k: float(f"{v:.6g}") if isinstance(v, float) else v for k, v in figures.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
