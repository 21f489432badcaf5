"""The attention-on-target score and the bootstrap interval of its mean."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.analysis import (
    MeanInterval,
    attention_score,
    attention_scores,
    bootstrap_mean,
    dilate_masks,
)
from causalnav.errors import ConfigError

H = W = 32


def target(rows: tuple[int, int] = (10, 16), cols: tuple[int, int] = (4, 12)) -> np.ndarray:
    mask = np.zeros((H, W), dtype=bool)
    mask[rows[0] : rows[1], cols[0] : cols[1]] = True
    return mask


@pytest.mark.parametrize("dilate", [0, 2, 3])
def test_map_equal_to_the_mask_scores_the_maximum(dilate: int) -> None:
    mask = target()
    grown = dilate_masks(mask, dilate)
    best = 1.0 / grown.mean()
    assert attention_score(mask.astype(float), mask, dilate) == pytest.approx(best)
    assert attention_score(grown.astype(float), mask, dilate) == pytest.approx(best)
    # no non-negative map does better
    rng = np.random.default_rng(0)
    assert (attention_scores(rng.random((50, H, W)), np.repeat(mask[None], 50, 0), dilate) < best).all()


def test_uniform_map_scores_exactly_one_and_a_map_off_target_zero() -> None:
    mask = target()
    assert attention_score(np.full((H, W), 0.3), mask) == 1.0
    off = ~dilate_masks(mask, 2)
    assert attention_score(off.astype(float), mask) == 0.0


def test_dilation_is_a_square_of_the_given_radius() -> None:
    mask = np.zeros((H, W), dtype=bool)
    mask[10, 20] = True
    grown = dilate_masks(mask, 2)
    assert grown.sum() == 25 and grown[8:13, 18:23].all()
    assert dilate_masks(mask, 0).sum() == 1
    with pytest.raises(ConfigError, match="dilate"):
        dilate_masks(mask, -1)


def test_scores_are_vectorised_frame_by_frame() -> None:
    rng = np.random.default_rng(1)
    maps = rng.random((4, H, W))
    masks = np.stack([target(), target((0, 5), (0, 5)), np.zeros((H, W), bool), target()])
    maps[3] = 0.0
    scores = attention_scores(maps, masks, dilate=1)
    assert scores.shape == (4,)
    for i in range(2):
        assert scores[i] == pytest.approx(attention_score(maps[i], masks[i], dilate=1))
    assert np.isnan(scores[2])  # no target in view
    assert np.isnan(scores[3])  # no saliency at all


def test_bad_inputs() -> None:
    mask = target()
    with pytest.raises(ConfigError, match="boolean"):
        attention_scores(np.ones((1, H, W)), mask[None].astype(int))
    with pytest.raises(ConfigError, match="non-negative"):
        attention_scores(-np.ones((1, H, W)), mask[None])
    with pytest.raises(ConfigError, match=r"\(N, H, W\)"):
        attention_scores(np.ones((1, H, W)), mask[None, :-1])


def test_bootstrap_interval() -> None:
    rng = np.random.default_rng(2)
    values = rng.normal(2.0, 1.0, size=400)
    result = bootstrap_mean(np.append(values, np.nan), resamples=2000, seed=3)
    assert isinstance(result, MeanInterval) and result.n == 400
    assert result.mean == pytest.approx(values.mean())
    assert result.lo < result.mean < result.hi
    # the interval is close to the normal one, +-1.96 standard errors
    half = 1.96 * values.std(ddof=1) / np.sqrt(len(values))
    assert result.hi - result.lo == pytest.approx(2 * half, rel=0.15)
    assert bootstrap_mean(values, seed=3) == bootstrap_mean(values, seed=3)  # seeded
    mean, lo, hi, n = bootstrap_mean([np.nan])
    assert n == 0 and np.isnan(mean) and np.isnan(lo) and np.isnan(hi)
    assert bootstrap_mean([1.5]) == (1.5, 1.5, 1.5, 1)
    with pytest.raises(ConfigError):
        bootstrap_mean(values, level=1.0)
