"""Training throughput of the recipe (keypoint readout, 64 px): the fused keypoint head against
the same head in PyTorch ops, alone and inside a whole training step.

    python benchmarks/train_throughput.py            # table
    python benchmarks/train_throughput.py --json     # table, then one JSON line with the figures
    python benchmarks/train_throughput.py --batch 1 --steps 4 --repeats 1 --models cnn --json  # tiny
    python benchmarks/train_throughput.py --models ncp --profile --data DATASET  # + where a step goes

Figures (CPU, ``--threads`` torch threads; the baseline and the new path measured alternately,
round-robin, in the same run, on the same inputs and weights):

- ``head_fused_vs_eager``: forward + backward of :class:`~causalnav.models.conv_head.KeypointHead`
  alone on ``batch x steps`` frames (the conv, ReLU, softmax and sums; the images need no
  gradient, as in training) with :mod:`causalnav.models.keypoint_kernel` against
  ``fused = False`` (goal >= 2.5);
- ``train_step_fused_vs_eager_<model>``: one training step of the recipe's model (the same batch
  of ``--batch`` windows x ``--steps`` frames, the cosine loss of training, backward, Adam) with
  either head (goal >= 1.8); ``train_step_fused_vs_eager`` is the NCP's;
- ``train_windows_per_s_<model>`` (fused, the default) and ``train_windows_per_s_<model>_eager``;
- ``validation_step_fused_vs_eager``: the NCP's forward pass without gradients (validation);
- with ``--runs-at-once``: ``train_2x1_vs_1x2_<model>``, the training windows per second of two
  processes training at once on one torch thread each (a preset's ``[train] workers = 2``) over
  one process on two threads (``workers = 1``), each side a fresh process timing ``--repeats``
  fused steps, the sides alternated ``--rounds`` times (median); ``train_2x1_vs_1x2`` is the
  first model's.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import torch

import causalnav  # noqa: F401
from causalnav.models import build_model
from causalnav.models.conv_head import KeypointHead
from causalnav.models.keypoint_kernel import kernel_available
from causalnav.training.losses import cosine_terms
from models import timed_many  # benchmarks/models.py

SIZE = 64
#: The recipe's models (the ``recover`` preset trains ncp, lstm and cnn on the keypoint readout).
MODELS = ("ncp", "cnn")


def head_step(head: KeypointHead, images: torch.Tensor, fused: bool) -> Callable[[], None]:
    weights = torch.randn(images.shape[0], 16, 2, generator=torch.Generator().manual_seed(1))

    def step() -> None:
        head.fused = fused
        head.zero_grad(set_to_none=True)
        (head(images) * weights).sum().backward()

    return step


def training_steps(name: str, batch: int, steps: int) -> tuple[dict[str, Callable[[], None]], Any]:
    """One recipe training step of ``name`` with the fused and with the eager head: the same
    model, weights (reset before each step), batch and optimizer settings."""
    torch.manual_seed(0)
    policy = build_model(name, SIZE, readout="keypoints").train()
    start = {k: v.clone() for k, v in policy.state_dict().items()}
    opt = torch.optim.Adam(policy.parameters(), lr=5e-4, betas=(0.9, 0.999))
    g = torch.Generator().manual_seed(2)
    images = torch.rand(batch, steps, 3, SIZE, SIZE, generator=g)
    labels = torch.nn.functional.normalize(torch.randn(batch, steps, 3, generator=g), dim=-1)

    def make(fused: bool) -> Callable[[], None]:
        def step() -> None:
            policy.conv.fused = fused
            with torch.no_grad():
                policy.load_state_dict(start)
            opt.zero_grad(set_to_none=True)
            directions, _ = policy(images)
            total, count = cosine_terms(directions, labels)
            (total / count.clamp_min(1.0)).backward()
            opt.step()

        return step

    def validate(fused: bool) -> Callable[[], None]:
        def step() -> None:
            policy.conv.fused = fused
            with torch.no_grad():
                cosine_terms(policy(images)[0], labels)

        return step

    return {"fused": make(True), "eager": make(False), "val_fused": validate(True),
            "val_eager": validate(False)}, policy


def stage_profile(name: str, batch: int, steps: int, repeats: int, data: str | None) -> dict[str, dict[str, float]]:
    """Median ms of each stage of one recipe training step of ``name`` (fused and eager head,
    alternately): ``data`` (``batch`` training windows read from the dataset at ``data`` and
    stacked, as the loader does; only with ``data``), ``head`` (the keypoint head's forward on
    ``batch x steps`` frames), ``cell`` (the sequence runner's forward), ``loss``, ``backward``
    (all of it; ``head_backward`` = the head's forward + backward alone minus its forward),
    ``optimizer`` (Adam + constraints) and ``validation`` (one batch's forward without grad)."""
    import statistics
    import time

    torch.manual_seed(0)
    policy = build_model(name, SIZE, readout="keypoints").train()
    opt = torch.optim.Adam(policy.parameters(), lr=5e-4, betas=(0.9, 0.999))
    g = torch.Generator().manual_seed(2)
    images = torch.rand(batch, steps, 3, SIZE, SIZE, generator=g)
    labels = torch.nn.functional.normalize(torch.randn(batch, steps, 3, generator=g), dim=-1)
    windows = None
    if data is not None:
        import functools

        from causalnav.data.windows import WindowDataset
        from causalnav.models.inputs import frames_to_input

        windows = WindowDataset(data, "train", window=steps, stride=16, transform=functools.partial(
            frames_to_input, memory_format=torch.contiguous_format))
    times: dict[str, dict[str, list[float]]] = {"fused": {}, "eager": {}}
    for r in range(repeats + 1):  # the first round warms up
        for mode in ("eager", "fused"):
            policy.conv.fused = mode == "fused"
            out = times[mode]

            def lap(key: str, t0: float, out: dict[str, list[float]] = out, r: int = r) -> float:
                now = time.perf_counter()
                if r:
                    out.setdefault(key, []).append(1e3 * (now - t0))
                return now

            t = time.perf_counter()
            if windows is not None:
                picks = [(r * batch + i) * 7919 % len(windows) for i in range(batch)]
                items = [windows[i] for i in picks]
                torch.stack([x for x, _ in items]), torch.stack([y for _, y in items])
                t = lap("data", t)
            opt.zero_grad(set_to_none=True)
            feats = policy.encode(images.reshape(batch * steps, 3, SIZE, SIZE)).reshape(batch, steps, -1)
            t = lap("head", t)
            directions, _ = policy.runner(feats, None, None)
            t = lap("cell", t)
            total, count = cosine_terms(directions, labels)
            loss = total / count.clamp_min(1.0)
            t = lap("loss", t)
            loss.backward()
            t = lap("backward", t)
            opt.step()
            policy.apply_constraints()
            t = lap("optimizer", t)
            with torch.no_grad():
                cosine_terms(policy(images)[0], labels)
            t = lap("validation", t)
            frames = images.reshape(batch * steps, 3, SIZE, SIZE)
            policy.conv.zero_grad(set_to_none=True)
            t = time.perf_counter()
            policy.conv(frames).sum().backward()
            lap("head_fwd_bwd", t)
    result = {mode: {k: statistics.median(v) for k, v in stages.items()} for mode, stages in times.items()}
    for stages in result.values():
        stages["head_backward"] = stages.pop("head_fwd_bwd") - stages["head"]
        stages["step"] = sum(stages[k] for k in ("data", "head", "cell", "loss", "backward", "optimizer")
                             if k in stages)
    return result


def _worker(name: str, batch: int, steps: int, repeats: int) -> None:
    """``--worker``: time ``repeats`` fused training steps of ``name`` on this process's threads
    after one warm-up step; print the windows per second."""
    fns, _ = training_steps(name, batch, steps)
    fns["fused"]()
    start = time.perf_counter()
    for _ in range(repeats):
        fns["fused"]()
    print(batch * repeats / (time.perf_counter() - start))


def runs_at_once(name: str, batch: int, steps: int, repeats: int, rounds: int) -> dict[str, float]:
    """Windows/s of 2 processes x 1 thread (summed) and of 1 process x 2 threads, alternated."""
    def launch(threads: int) -> subprocess.Popen[str]:
        env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
        return subprocess.Popen([sys.executable, __file__, "--worker", name, "--threads", str(threads),
                                 "--batch", str(batch), "--steps", str(steps), "--repeats", str(repeats)],
                                stdout=subprocess.PIPE, text=True, env=env)

    def rate(procs: list[subprocess.Popen[str]]) -> float:
        outs = [p.communicate()[0] for p in procs]
        if any(p.returncode for p in procs):
            raise RuntimeError(f"a --worker process failed: {outs}")
        return sum(float(o.strip().splitlines()[-1]) for o in outs)

    two, one = [], []
    for _ in range(rounds):
        two.append(rate([launch(1), launch(1)]))
        one.append(rate([launch(2)]))
    return {"2x1": statistics.median(two), "1x2": statistics.median(one)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="end with one JSON line of figures")
    parser.add_argument("--threads", type=int, default=2, help="torch.set_num_threads (default 2)")
    parser.add_argument("--batch", type=int, default=8, help="windows per training batch (recipe: 8)")
    parser.add_argument("--steps", type=int, default=64, help="frames per window (recipe: 64)")
    parser.add_argument("--repeats", type=int, default=7, help="round-robin repeats (median)")
    parser.add_argument("--models", default=",".join(MODELS), help="comma-separated (default ncp,cnn)")
    parser.add_argument("--profile", action="store_true",
                        help="also time each stage of the first model's training step (fused and eager)")
    parser.add_argument("--data", default=None, help="a dataset folder: --profile also times reading batches")
    parser.add_argument("--runs-at-once", action="store_true",
                        help="also time 2 training processes on 1 thread each against 1 on 2 threads")
    parser.add_argument("--rounds", type=int, default=3, help="--runs-at-once: alternated rounds (median)")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)  # one timed process of --runs-at-once
    args = parser.parse_args(argv)
    if args.worker:
        torch.set_num_threads(args.threads)
        _worker(args.worker, args.batch, args.steps, args.repeats)
        return 0
    models = [m for m in args.models.split(",") if m]
    if min(args.batch, args.steps, args.repeats, args.threads) < 1 or not models:
        parser.error("--batch, --steps, --repeats and --threads must be >= 1, --models non-empty")
    if not kernel_available():
        parser.error("the fused keypoint kernel is not available here (see the warning): no C++ compiler?")
    torch.set_num_threads(args.threads)
    frames = args.batch * args.steps
    figures: dict[str, Any] = {"image_size": SIZE, "threads": args.threads, "batch": args.batch,
                               "steps": args.steps}

    torch.manual_seed(0)
    head = KeypointHead(SIZE)
    images = torch.rand(frames, 3, SIZE, SIZE, generator=torch.Generator().manual_seed(0))
    t = timed_many({"eager": head_step(head, images, False), "fused": head_step(head, images, True)},
                   args.repeats, warmup=1, budget_s=120.0)
    figures["head_eager_ms"], figures["head_fused_ms"] = 1e3 * t["eager"], 1e3 * t["fused"]
    figures["head_fused_vs_eager"] = t["eager"] / t["fused"]

    for name in models:
        fns, _ = training_steps(name, args.batch, args.steps)
        t = timed_many(fns, args.repeats, warmup=1, budget_s=240.0)
        figures[f"train_windows_per_s_{name}"] = args.batch / t["fused"]
        figures[f"train_windows_per_s_{name}_eager"] = args.batch / t["eager"]
        figures[f"train_step_fused_vs_eager_{name}"] = t["eager"] / t["fused"]
        figures[f"validation_step_fused_vs_eager_{name}"] = t["val_eager"] / t["val_fused"]
    first = "ncp" if "ncp" in models else models[0]
    if args.runs_at_once:
        for name in models:
            r = runs_at_once(name, args.batch, args.steps, args.repeats, args.rounds)
            figures[f"train_windows_per_s_{name}_2x1"], figures[f"train_windows_per_s_{name}_1x2"] = r["2x1"], r["1x2"]
            figures[f"train_2x1_vs_1x2_{name}"] = r["2x1"] / r["1x2"]
        figures["train_2x1_vs_1x2"] = figures[f"train_2x1_vs_1x2_{first}"]
    figures["train_step_fused_vs_eager"] = figures[f"train_step_fused_vs_eager_{first}"]
    figures["validation_step_fused_vs_eager"] = figures[f"validation_step_fused_vs_eager_{first}"]

    print(f"Training throughput, keypoint readout, {SIZE} px, {args.batch} windows x {args.steps} frames, "
          f"{args.threads} torch threads (baseline: the same head in PyTorch ops, measured alternately)")
    print(f"  {'keypoint head fwd+bwd, ' + str(frames) + ' frames':<44} eager {figures['head_eager_ms']:8.1f} ms"
          f"  fused {figures['head_fused_ms']:8.1f} ms  {figures['head_fused_vs_eager']:.2f}x (goal >= 2.5)")
    for name in models:
        print(f"  {'training step, ' + name:<44} eager {figures[f'train_windows_per_s_{name}_eager']:8.2f} w/s"
              f"  fused {figures[f'train_windows_per_s_{name}']:8.2f} w/s"
              f"  {figures[f'train_step_fused_vs_eager_{name}']:.2f}x (goal >= 1.8); validation step "
              f"{figures[f'validation_step_fused_vs_eager_{name}']:.2f}x")
    if args.runs_at_once:
        for name in models:
            print(f"  {'two runs at once, ' + name:<44} 1 x 2 threads {figures[f'train_windows_per_s_{name}_1x2']:8.2f} w/s"
                  f"  2 x 1 thread {figures[f'train_windows_per_s_{name}_2x1']:8.2f} w/s"
                  f"  {figures[f'train_2x1_vs_1x2_{name}']:.2f}x")
    if args.profile:
        stages = stage_profile(models[0], args.batch, args.steps, args.repeats, args.data)
        print(f"  stages of one {models[0]} training step, median ms (eager head / fused head):")
        for key in stages["eager"]:
            e, f = stages["eager"][key], stages["fused"][key]
            print(f"    {key:<14} {e:9.1f} {f:9.1f}")
            figures[f"profile_{models[0]}_{key}_ms_eager"], figures[f"profile_{models[0]}_{key}_ms_fused"] = e, f
    if args.json:
        print(json.dumps({k: float(f"{v:.6g}") if isinstance(v, float) else v for k, v in figures.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
