"""Interventions during a flight: the scene really changes, and the expert follows the cause."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.evaluation import EvalConfig, evaluate, read_records
from causalnav.evaluation.interventions import Distractor, MoveTarget
from causalnav.expert import ExpertPilot
from causalnav.tasks import rollout

SEED = 2**32 + 11


def fly(intervention: object, seed: int = SEED) -> tuple[object, object]:
    env = gym.make("causalnav/Forest-v0", image_size=32, task="static", max_episode_steps=1200)
    try:
        _, info = env.reset(seed=seed)
        first = np.array(info["marker"])
        outcome = rollout(env, ExpertPilot(), seed=seed, observers=[intervention])
        return outcome, (first, env.unwrapped.marker_positions().copy())
    finally:
        env.close()


def test_move_target_moves_the_cube_and_the_expert_retargets() -> None:
    change = MoveTarget(SEED, at_s=1.0)
    outcome, (first, markers) = fly(change)
    assert change.applied_at == pytest.approx(1.0) and change.new_target is not None
    assert np.linalg.norm(change.new_target - first) >= 4.0
    np.testing.assert_allclose(markers[0], change.new_target)  # the cube really moved
    assert outcome.success  # judged on the new target ...
    assert outcome.final_distance < 1.5 and outcome.task["distance"] < 1.5
    assert change.summary()["retarget_s"] is not None  # ... and the expert turned to face it


def test_distractor_appears_beside_the_target_and_the_expert_ignores_it() -> None:
    change = Distractor(SEED, at_s=1.0)
    outcome, (first, markers) = fly(change)
    assert change.position is not None
    np.testing.assert_allclose(markers[-1], change.position)  # a second red cube is in the scene
    assert 2.4 <= np.linalg.norm(change.position - first) <= 5.1
    assert outcome.success and not change.summary()["distractor_reached"]


@pytest.mark.slow
def test_evaluate_records_interventions(tmp_path: Path) -> None:
    evaluate(EvalConfig(pilots=("expert",), trials=2, intervention="move-target",
                        intervention_s=1.0, out=tmp_path, progress=False))
    records = read_records(tmp_path / "expert" / "any" / "forest" / "static-clear+move-target")
    assert len(records) == 2
    assert all(r["intervention"] == "move-target" for r in records.values())
    applied = [r for r in records.values() if r["intervention_s"] is not None]
    assert applied and all(r["success"] for r in applied)
    with pytest.raises(ConfigError, match="static target"):
        EvalConfig(pilots=("expert",), cells=("chase-clear",), intervention="distractor")
    with pytest.raises(ConfigError, match="unknown intervention"):
        EvalConfig(pilots=("expert",), intervention="earthquake")
