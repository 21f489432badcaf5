"""``causalnav attention``: how much of each run's saliency falls on the target, per weather.

The paper shows where its networks look only as pictures; this puts a number on it. For the
recorded frames of one split of a dataset (or of a ``flights/`` folder, with ``split="all"``):

1. at most ``max_frames`` records are drawn (without replacement, seeded) and re-rendered from
   their stored simulator state (:class:`~causalnav.analysis.rerender.Rerenderer`): the clear
   frame, its depth and the target cube's exact segmentation mask. The re-render is checked
   against the recording (:func:`~causalnav.analysis.rerender.reproduction_error`), so a
   dataset whose state does not reproduce its images cannot give masks in the wrong place;
2. only frames where the target is visible (``min_pixels`` or more mask pixels) are scored;
3. each weather's post-process is applied to the clear frame with the frame's own random
   stream, each run's saliency map is computed on the weathered frame, and the map is scored by
   :func:`~causalnav.analysis.attention.attention_scores` on the mask dilated by ``dilate`` px::

       score = (share of saliency mass inside the mask) / (share of the image the mask covers)

   1 = no preference for the target (a uniform map scores exactly 1), above 1 = the map
   concentrates on the target, 0 = never on it. The maximum, reached by a map that is the mask
   itself, is ``image area / dilated mask area`` (large for a small, far target);
4. per run x weather: the mean score, its 95% percentile-bootstrap interval, the median and the
   number of frames, beside two reference rows: the uniform map (1) and the mask itself (the
   maximum on these frames).

Written to ``OUT``: ``attention.md``, ``attention.csv``, ``attention.json`` (settings and rows),
``attention_scores.npz`` (per-frame scores) and ``attention_hist.png``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from causalnav.analysis.attention_table import (
    AttentionRow,
    AttentionScores,
    AttentionTable,
    build_table,
    write_outputs,
)
from causalnav.errors import ConfigError, DataError

__all__ = [
    "PAPER_WEATHERS",
    "AttentionConfig",
    "AttentionResult",
    "AttentionRow",
    "AttentionScores",
    "AttentionTable",
    "attention_on_target",
]

#: The paper's four weathers (the default of ``--weather``).
PAPER_WEATHERS: tuple[str, ...] = ("clear", "fog", "light-rain", "heavy-rain")
#: Splits accepted by ``--split``: a dataset split, or every episode.
SPLIT_CHOICES: tuple[str, ...] = ("train", "val", "test", "all")
#: Sub-stream of the frame sample (``default_rng([seed, ATTENTION_STREAM])``).
ATTENTION_STREAM = 0xA77E
#: Largest mean |recorded - re-rendered| (0..255) accepted as "the state reproduces the image".
REPRODUCTION_TOLERANCE = 2.0


class NoTargetFramesError(DataError):
    """No sampled frame shows the target large enough to score attention on it."""


#: What a pipeline writes in an attention folder instead of the scores when the dataset has no
#: frame to score (the reason inside); the report shows it, and a rerun does not try again.
SKIPPED_FILE = "skipped.md"


@dataclass(frozen=True)
class AttentionConfig:
    """Settings of :func:`attention_on_target`.

    Attributes:
        runs: run folders or checkpoint files, >= 1; all must take the dataset's image size.
        data: dataset folder (or a ``flights/`` folder).
        out: folder for the tables, scores and figure.
        split: ``train``, ``val``, ``test`` (default; the held-out episodes) or ``all``.
        weathers: weather ids or aliases, applied to the clear re-render (default: the paper's).
        max_frames: at most this many records are re-rendered and considered (None: all).
        seed: seeds the frame sample and the bootstrap.
        method: saliency method (``visual-backprop`` or ``integrated-gradients``).
        dilate: mask dilation, px (a map on the target's edge still counts).
        min_pixels: a frame is scored when its (undilated) mask has at least this many pixels.
        resamples: bootstrap resamples of each mean.
        batch_size: frames per saliency batch.
        progress: show progress bars.
    """

    runs: tuple[Path, ...]
    data: Path
    out: Path
    split: str = "test"
    weathers: tuple[str, ...] = PAPER_WEATHERS
    max_frames: int | None = 1000
    seed: int = 0
    method: str = "visual-backprop"
    dilate: int = 2
    min_pixels: int = 4
    resamples: int = 2000
    batch_size: int = 64
    progress: bool = True

    def __post_init__(self) -> None:
        from causalnav.analysis.saliency import SALIENCY_METHODS
        from causalnav.errors import unknown_name
        from causalnav.weather import resolve_weather_name

        if isinstance(self.runs, (str, Path)) or isinstance(self.weathers, str):
            raise ConfigError("runs and weathers must be tuples, e.g. runs=(Path('runs/.../seed0'),)")
        object.__setattr__(self, "runs", tuple(Path(r) for r in self.runs))
        object.__setattr__(self, "data", Path(self.data))
        object.__setattr__(self, "out", Path(self.out))
        if not self.runs:
            raise ConfigError("give at least one run (--run runs/<task>-<world>/<model>/seed<k>)")
        if not self.weathers:
            raise ConfigError(f"give at least one weather, e.g. {', '.join(PAPER_WEATHERS)}")
        ids = tuple(resolve_weather_name(w) for w in self.weathers)
        if len(set(ids)) != len(ids):
            raise ConfigError(f"weathers {list(self.weathers)} name one weather twice ({list(ids)})")
        object.__setattr__(self, "weathers", ids)
        if self.split not in SPLIT_CHOICES:
            raise unknown_name("split", self.split, SPLIT_CHOICES)
        if self.method not in SALIENCY_METHODS:
            raise unknown_name("saliency method", self.method, SALIENCY_METHODS)
        for name in ("seed", "dilate", "min_pixels", "resamples", "batch_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{name}={value!r}; use an integer")
        if self.max_frames is not None and (isinstance(self.max_frames, bool)
                                            or not isinstance(self.max_frames, int)
                                            or self.max_frames < 1):  # fmt: skip
            raise ConfigError(f"max_frames={self.max_frames!r}; use an integer >= 1 or None (all)")
        if self.seed < 0 or self.dilate < 0 or self.min_pixels < 1 or self.resamples < 1 \
                or self.batch_size < 1:
            raise ConfigError(
                f"seed={self.seed}, dilate={self.dilate}, min_pixels={self.min_pixels}, "
                f"resamples={self.resamples}, batch_size={self.batch_size}: use seed >= 0, "
                "dilate >= 0, min_pixels >= 1, resamples >= 1, batch_size >= 1"
            )


@dataclass(frozen=True, eq=False)
class AttentionResult:
    """What :func:`attention_on_target` computed and wrote (``files``: name -> path)."""

    table: AttentionTable
    scores: AttentionScores
    files: dict[str, Path]


def sample_frames(lengths: dict[int, int], max_frames: int | None, seed: int) -> dict[int, NDArray[np.int64]]:
    """Records to consider per slot: all of them, or ``max_frames`` drawn without replacement
    from all records of all episodes with ``default_rng([seed, ATTENTION_STREAM])`` (sorted)."""
    slots = sorted(lengths)
    total = sum(lengths[s] for s in slots)
    flat = np.arange(total)
    if max_frames is not None and total > max_frames:
        rng = np.random.default_rng([seed, ATTENTION_STREAM])
        flat = np.sort(rng.choice(total, size=max_frames, replace=False))
    starts = np.cumsum([0] + [lengths[s] for s in slots])
    out: dict[int, NDArray[np.int64]] = {}
    for k, slot in enumerate(slots):
        inside = flat[(flat >= starts[k]) & (flat < starts[k + 1])] - starts[k]
        if len(inside):
            out[slot] = inside.astype(np.int64)
    return out


def attention_on_target(config: AttentionConfig) -> AttentionResult:
    """Score every run under every weather on the visible-target frames of ``config.split`` and
    write the table, the per-frame scores and the histogram (see the module docstring)."""
    from rich.progress import Progress

    from causalnav.analysis.attention import attention_scores
    from causalnav.analysis.rerender import (
        RenderedFrames,
        Rerenderer,
        reproduction_error,
        weathered,
    )
    from causalnav.analysis.saliency import saliency
    from causalnav.analysis.sources import (
        check_image_sizes,
        load_runs,
        open_source,
        run_labels,
        split_entries,
    )
    from causalnav.weather import make_weather

    runs = load_runs(config.runs)
    labels = run_labels(runs)
    dataset = open_source(config.data)
    check_image_sizes(runs, dataset)
    entries = split_entries(dataset, config.split)
    chosen = sample_frames({e.slot: e.length for e in entries}, config.max_frames, config.seed)
    sampled = sum(len(v) for v in chosen.values())

    weathers = [make_weather(w) for w in config.weathers]
    per_weather: list[list[NDArray[np.uint8]]] = [[] for _ in weathers]
    masks, slots, records, error = [], [], [], 0.0
    with Progress(disable=not config.progress, transient=True) as progress:
        task = progress.add_task("re-render", total=sampled)
        with Rerenderer(dataset) as renderer:
            for slot, recs in chosen.items():
                frames = renderer.render(slot, recs)
                error = max(error, reproduction_error(dataset, slot, frames))
                visible = frames.target_mask.sum(axis=(1, 2)) >= config.min_pixels
                seen = RenderedFrames(frames.records[visible], frames.rgb[visible],
                                    frames.depth[visible], frames.target_mask[visible])  # fmt: skip
                seed = int(dataset.attrs(slot)["episode_seed"])
                for w, weather in enumerate(weathers):
                    per_weather[w].append(weathered(seen, weather, seed))
                masks.append(seen.target_mask)
                slots.append(np.full(int(visible.sum()), slot, np.int64))
                records.append(seen.records)
                progress.advance(task, len(recs))
    if error > REPRODUCTION_TOLERANCE:
        raise DataError(
            f"{dataset.root}: frames re-rendered from the stored simulator state differ from the "
            f"recorded images (mean |difference| up to {error:.1f} of 255), so the target masks "
            "would not match the frames; the dataset was recorded by another causalnav version "
            "or renderer: re-collect it"
        )
    mask = np.concatenate(masks) if masks else np.zeros((0, 1, 1), bool)
    if not len(mask):
        total = sum(e.length for e in entries)
        more = "raise --max-frames, " if sampled < total else ""
        raise NoTargetFramesError(
            f"none of the {sampled} sampled frames (of {total}) of {dataset.root} (split "
            f"{config.split!r}) shows the target with >= {config.min_pixels} px; {more}lower "
            "--min-pixels or use another split or dataset"
        )
    scores = np.full((len(runs), len(weathers), len(mask)), np.nan)
    with Progress(disable=not config.progress, transient=True) as progress:
        task = progress.add_task(f"{config.method}", total=len(runs) * len(weathers) * len(mask))
        for w in range(len(weathers)):
            images = np.concatenate(per_weather[w])
            for r, run in enumerate(runs):
                for start in range(0, len(images), config.batch_size):
                    stop = min(start + config.batch_size, len(images))
                    maps = saliency(run.policy, images[start:stop], config.method)
                    scores[r, w, start:stop] = attention_scores(maps, mask[start:stop], config.dilate)
                    progress.advance(task, stop - start)
    # the same architectures untrained (seeded): a saturated red cube lifts even a random conv
    # head above 1, so a trained model's score means something only beside its untrained twin
    untrained = _untrained_scores(runs, np.concatenate(per_weather[0]), mask, config)
    result_scores = AttentionScores(
        labels=tuple(labels), weathers=config.weathers, scores=scores,
        slots=np.concatenate(slots), records=np.concatenate(records),
        mask_pixels=mask.sum(axis=(1, 2)).astype(np.int64),
        uniform=attention_scores(np.ones(mask.shape, np.float32), mask, config.dilate),
        mask=attention_scores(mask.astype(np.float32), mask, config.dilate),
        sampled=sampled, reproduction_error=error,
    )  # fmt: skip
    settings = {
        "data": str(dataset.root), "split": config.split, "runs": [str(r.path.parent) for r in runs],
        "labels": labels, "weathers": list(config.weathers), "method": config.method,
        "dilate": config.dilate, "min_pixels": config.min_pixels, "max_frames": config.max_frames,
        "seed": config.seed, "resamples": config.resamples, "sampled": sampled,
        "scored": len(mask), "episodes": len(chosen), "reproduction_error": error,
    }  # fmt: skip
    table = build_table(result_scores, [str(r.path.parent) for r in runs], settings,
                        config.resamples, config.seed, untrained)  # fmt: skip
    return AttentionResult(table, result_scores, write_outputs(table, result_scores, config.out))


def _untrained_scores(runs: list[Any], images: NDArray[np.uint8], mask: NDArray[np.bool_],
                      config: AttentionConfig) -> dict[str, NDArray[np.float64]]:
    """Scores of each model family untrained (fresh weights seeded by ``config.seed``) on the
    first weather's frames."""
    import torch

    from causalnav.analysis.attention import attention_scores
    from causalnav.analysis.saliency import saliency
    from causalnav.models import Policy

    out: dict[str, NDArray[np.float64]] = {}
    for run in runs:
        family = str(run.meta.get("model"))
        if family in out:
            continue
        torch.manual_seed(config.seed)
        policy = Policy(run.policy.config).eval()
        values = np.full(len(mask), np.nan)
        for start in range(0, len(images), config.batch_size):
            stop = min(start + config.batch_size, len(images))
            maps = saliency(policy, images[start:stop], config.method)
            values[start:stop] = attention_scores(maps, mask[start:stop], config.dilate)
        out[family] = values
    return out


